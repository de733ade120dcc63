#!/usr/bin/env bash
# The npm peers of the tests (tests/peers/package-lock.json: tiktoken, @huggingface/tokenizers),
# installed with `npm ci` into tests/peers/node_modules. Nothing else installs them.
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
(cd "$peers" && npm ci --no-audit --no-fund --loglevel=error)
echo "$want" > "$stamp"
