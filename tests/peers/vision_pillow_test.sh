#!/usr/bin/env bash
# svla's JPEG decode, Pillow-exact resize and Emu3 normalisation against Debian's python3-pil
# (tests/peers/vision_pillow_peer.py). Skips (77) when /usr/bin/python3 lacks PIL or numpy;
# fails instead under CI=true (tests/support/peer.sh).
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:-$root/build}
. "$root/tests/support/peer.sh"
if ! /usr/bin/python3 -c 'import PIL, numpy' 2>/dev/null; then
    peer_missing "python3-pil / python3-numpy not installed (tools/deps/install.sh test)"
fi
[[ -x $build/bin/svla-vision ]] || { echo "missing $build/bin/svla-vision"; exit 1; }
SVLA_ROOT=$root SVLA_BUILD=$build exec /usr/bin/python3 "$root/tests/peers/vision_pillow_peer.py"
