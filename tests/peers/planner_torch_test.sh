#!/usr/bin/env bash
# svla's planner mode (svla-plan --greedy) against a PyTorch reference following StructVLA's
# inference_vision.py on the mini model, over all 25 BridgeData episodes (tests/peers/planner_torch_peer.py).
# Skips (77) without Debian's python3-torch / python3-pil / python3-numpy / python3-scipy or node (the
# Emu3 tiktoken peer); fails instead under CI=true (tests/support/peer.sh).
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:-$root/build}
. "$root/tests/support/peer.sh"
if ! /usr/bin/python3 -c 'import torch, PIL, numpy, scipy' 2>/dev/null; then
    peer_missing "python3-torch / python3-pil / python3-numpy / python3-scipy not installed (tools/deps/install.sh test)"
fi
command -v node >/dev/null && [[ -d $root/tests/peers/node_modules ]] || peer_missing "node or tests/peers/node_modules missing (npm ci in tests/peers)"
for b in svla-plan svla-convert svla-vision svla-keysteps; do [[ -x $build/bin/$b ]] || { echo "missing $build/bin/$b"; exit 1; }; done
SVLA_ROOT=$root SVLA_BUILD=$build exec /usr/bin/python3 "$root/tests/peers/planner_torch_peer.py" --threads 1
