#!/usr/bin/env bash
# svla's Emu3/Qwen text tokenizer against tiktoken (npm, WASM build of the Rust reference) on robot
# instructions, adversarial strings and seeded random strings. Details in tests/peers/tiktoken_peer.mjs.
# Ends with "N passed, N failed".
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:-$root/build}
if [[ ! -d $root/tests/peers/node_modules/tiktoken ]]; then
    echo "the npm peers are not installed: run tools/deps/install.sh test (tools/deps/test.post.sh)" >&2
    exit 1
fi
exec node "$root/tests/peers/tiktoken_peer.mjs" "$build/bin/svla-text"
