#!/usr/bin/env bash
# svla beside llama.cpp (npm's node-llama-cpp 3.21.1, its prebuilt CPU build; tools/bench/llamacpp_peer.mjs)
# on stories260K, greedy:
#   F32: llama.cpp's ids on ggml-org's stories260K.gguf are the expected ids (llama2.c's run.c), and svla's
#        f32 conversion of the same GGUF picks llama.cpp's next id at every one of the 256 positions;
#   Q8_0: the GGUF quantised to Q8_0 (tools/bench/gguf_q8.py), svla's int8-g32 conversion of it (the same
#        blocks) teacher-forced on llama.cpp's Q8_0 ids agrees on ≥ 97 % of the positions (measured 253/256:
#        ggml multiplies Q8_0 weights by Q8_0 activations, svla quantises activations otherwise; see
#        docs/kernels.md). Prints every agreement figure. A missing peer fails: never a skip.
# The speed comparison is in make bench (svla-bench --llamacpp), not here.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${SVLA_BUILD:-$root/build}/bin
data=$root/tests/data/stories260K
peer=$root/tools/bench/llamacpp_peer.mjs
py=/usr/bin/python3
greedy=$root/tests/peers/llamacpp_greedy.py
if [[ ! -d $root/tests/peers/node_modules/node-llama-cpp ]]; then
    echo "node-llama-cpp is not installed: run tools/deps/install.sh test (tools/deps/test.post.sh)" >&2
    exit 1
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
. "$root/tests/support/cli_check.sh"
ids_of() { "$py" -c "import json,sys; print(','.join(map(str, json.load(open(sys.argv[1]))['ids'])))" "$1"; }
agree() {  # image, peer ids file, then what llamacpp_greedy.py agree needs: prints its figure
    "$bin/svla-generate" --model "$1" --tokens "$(ids_of "$2")" --dump-logits "$out/logits" --mode decode > /dev/null 2>&1 &&
        "$py" "$greedy" agree "$2" "$out/logits" 512
}
at_least() {  # "agree A/N …" line, minimum share
    awk -v s="$2" '{ split($2, f, "/"); exit !(f[1] >= s * f[2]) }' <<< "$1"
}

gguf=$data/stories260K.gguf
peer_greedy() { node "$peer" greedy --model "$1" --tokens "$2" --steps "$3" > "$4"; }
check "llama.cpp runs (prebuilt, no build)" peer_greedy "$gguf" 1 256 "$out/f32_256.json"
check "llama.cpp F32: 256 steps from BOS = run.c's ids" "$py" "$greedy" expected "$data/expected/greedy_token_ids.json" bos_only_steps256 "$out/f32_256.json"
check "llama.cpp F32: 200 steps from BOS" bash -c "node '$peer' greedy --model '$gguf' --tokens 1 --steps 200 > '$out/f32_200.json' &&
    '$py' '$greedy' expected '$data/expected/greedy_token_ids.json' bos_only_steps200 '$out/f32_200.json'"
check "llama.cpp F32: 'Once upon a time', 64 steps" bash -c "node '$peer' greedy --model '$gguf' --tokens 1,403,407,261,378 --steps 64 > '$out/f32_64.json' &&
    '$py' '$greedy' expected '$data/expected/greedy_token_ids.json' prompt_once_upon_a_time_steps64 '$out/f32_64.json'"
check "svla-convert --gguf (f32)" "$bin/svla-convert" --gguf "$gguf" -o "$out/f32.svm"
r=$(agree "$out/f32.svm" "$out/f32_256.json"); echo "  svla f32 on llama.cpp's F32 ids: $r"
check "svla f32 = llama.cpp F32 at every position" at_least "$r" 1

check "gguf_q8.py: stories260K as Q8_0" "$py" "$root/tools/bench/gguf_q8.py" --from "$gguf" -o "$out/q8.gguf"
check "svla-convert --gguf Q8_0 --quant int8-g32" "$bin/svla-convert" --gguf "$out/q8.gguf" --quant int8-g32 -o "$out/q8.svm"
check "llama.cpp Q8_0: 256 steps from BOS" peer_greedy "$out/q8.gguf" 1 256 "$out/q8_256.json"
r=$(agree "$out/q8.svm" "$out/q8_256.json"); echo "  svla int8-g32 on llama.cpp's Q8_0 ids: $r"
check "svla int8-g32 ≈ llama.cpp Q8_0 (≥ 97 % of positions)" at_least "$r" 0.97
r=$(agree "$out/f32.svm" "$out/q8_256.json"); echo "  (svla f32 on llama.cpp's Q8_0 ids: $r)"
r=$(agree "$out/q8.svm" "$out/f32_256.json"); echo "  (svla int8-g32 on run.c's F32 ids: $r)"
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
