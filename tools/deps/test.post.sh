#!/usr/bin/env bash
# The npm peers of the tests (tests/peers/package-lock.json: tiktoken, @huggingface/tokenizers, and
# node-llama-cpp with its prebuilt llama.cpp for the CPU), installed with `npm ci` into
# tests/peers/node_modules. Nothing else installs them. node-llama-cpp's install step never builds
# or downloads llama.cpp here (NODE_LLAMA_CPP_SKIP_DOWNLOAD): its prebuilt binary comes from npm as
# @node-llama-cpp/linux-x64 (…-arm64 on arm64), and tools/bench/llamacpp_peer.mjs refuses to build
# (getLlama({build: "never"})) — a host without a working prebuilt fails llamacpp_peer_test.sh.
# npm installs every optional platform package that fits linux (the CUDA and Vulkan builds too,
# ~0.7 GB in all); only the CPU one is loaded.
#
#   tools/deps/test.post.sh [--check]
#
# Does nothing when node_modules was installed from the current package.json + package-lock.json
# (a stamp holds their hash). With --check and not root it only says what to run.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
peers=$root/tests/peers
stamp=$peers/node_modules/.svla-lock.sha256
want=$(cat "$peers/package.json" "$peers/package-lock.json" | sha256sum | cut -d' ' -f1)
if [[ -f $stamp && $(cat "$stamp") == "$want" ]]; then
    exit 0
fi
if [[ ${1:-} == --check && $(id -u) -ne 0 ]]; then
    echo "svla: the npm peers in tests/peers are missing or stale; run: tools/deps/install.sh test" >&2
    exit 1
fi
if ! command -v npm > /dev/null; then
    echo "svla: npm not found; the npm peers need Node.js 20 and npm" >&2
    exit 1
fi
echo "svla: installing the npm peers (npm ci in tests/peers)"
(cd "$peers" && NODE_LLAMA_CPP_SKIP_DOWNLOAD=true npm ci --no-audit --no-fund --loglevel=error)
echo "$want" > "$stamp"
