#!/usr/bin/env bash
# RoPE rope_scaling (linear, dynamic NTK) and the max_position_embeddings override: svla-convert --hf,
# svla-inspect and the decoder against a PyTorch pass from Emu3's formulas (tests/peers/rope_scaling_torch.py).
set -u
. "$(dirname "$0")/../support/peer.sh"
if ! /usr/bin/python3 -c 'import torch, numpy' 2>/dev/null; then
    peer_missing "/usr/bin/python3 lacks torch or numpy (tools/deps/install.sh test)"
fi
exec /usr/bin/python3 "$(dirname "$0")/rope_scaling_torch.py" "${SVLA_BUILD:?}/bin"
