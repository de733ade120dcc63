#!/usr/bin/env bash
# svla-policy end to end on synthetic StructVLA images: the prompts against an independent Python
# builder (prompt_peer.py) with tiktoken's instruction ids, and KV reuse against full re-prefill.
# Details in tests/peers/svla_policy_peer.py.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
if [[ ! -d $root/tests/peers/node_modules/tiktoken ]]; then
    echo "the npm peers are not installed: run tools/deps/install.sh test (tools/deps/test.post.sh)" >&2
    exit 1
fi
exec /usr/bin/python3 "$root/tests/peers/svla_policy_peer.py" "${SVLA_BUILD:?}/bin"
