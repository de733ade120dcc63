#!/usr/bin/env bash
# svla's FAST codec against scipy.fft and @huggingface/tokenizers (npm) on the three UniVLA tokenizers:
# golden vectors, >= 1000 random smooth chunks each (encode and decode), malformed sequences, relaxed mode.
# Details in tests/peers/fast_peer.py. Ends with "N passed, N failed".
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:-$root/build}
if [[ ! -d $root/tests/peers/node_modules/@huggingface/tokenizers ]]; then
    echo "the npm peers are not installed: run tools/deps/install.sh test (tools/deps/test.post.sh)" >&2
    exit 1
fi
cd "$root/tests/peers"
exec /usr/bin/python3 fast_peer.py --build "$build" --chunks "${SVLA_FAST_PEER_CHUNKS:-1000}"
