#!/usr/bin/env bash
# svla's Emu3 VQ decoder against a PyTorch model of the same architecture (random weights at ch 32 with
# Emu3's ch_mult, and the mini model's trained tokenizer; tests/peers/vq_decoder_torch_peer.py). Skips
# (77) without Debian's python3-torch / python3-pil / python3-numpy; fails instead under CI=true
# (tests/support/peer.sh).
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:-$root/build}
. "$root/tests/support/peer.sh"
if ! /usr/bin/python3 -c 'import torch, PIL, numpy' 2>/dev/null; then
    peer_missing "python3-torch / python3-pil / python3-numpy not installed (tools/deps/install.sh test)"
fi
for b in svla-vision svla-convert; do [[ -x $build/bin/$b ]] || { echo "missing $build/bin/$b"; exit 1; }; done
SVLA_ROOT=$root SVLA_BUILD=$build exec /usr/bin/python3 "$root/tests/peers/vq_decoder_torch_peer.py"
