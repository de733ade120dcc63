#!/usr/bin/env bash
# svla-convert --hf --lora against the same LoRA merge in PyTorch (tests/peers/lora_torch.py).
set -u
. "$(dirname "$0")/../support/peer.sh"
if ! /usr/bin/python3 -c 'import torch, numpy' 2>/dev/null; then
    peer_missing "/usr/bin/python3 lacks torch or numpy (tools/deps/install.sh test)"
fi
exec /usr/bin/python3 "$(dirname "$0")/lora_torch.py" "${SVLA_BUILD:?}/bin"
