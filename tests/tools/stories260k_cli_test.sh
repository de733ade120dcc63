#!/usr/bin/env bash
# Acceptance: stories260K, converted by svla-convert from the llama2.c checkpoint and from the GGUF,
# printed by svla-generate exactly as llama2.c's run prints it (the expected files are run.c's stdout;
# llama2.c's test_all.py compares stdout[:-1] with the text, so the final newline is checked apart).
set -u
bin=${SVLA_BUILD:?}/bin
data=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}/tests/data/stories260K
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
passed=0 failed=0
check() {  # name, then a command that succeeds when the check passes
    local name=$1; shift
    if "$@"; then echo "PASS  $name"; passed=$((passed + 1)); else echo "FAIL  $name"; failed=$((failed + 1)); fi
}
same_text() {  # expected file, output file: equal without the final newline, and both end in one
    cmp <(head -c -1 "$1") <(head -c -1 "$2") && [[ $(tail -c 1 "$2" | od -An -tx1) == " 0a" ]]
}

check "convert --llama2c" "$bin/svla-convert" --llama2c "$data/stories260K.bin" --tokenizer "$data/tok512.bin" -o "$work/bin.svm"
check "convert --gguf" "$bin/svla-convert" --gguf "$data/stories260K.gguf" -o "$work/gguf.svm"
for model in bin gguf; do
    "$bin/svla-generate" --model "$work/$model.svm" --steps 200 --temperature 0 > "$work/$model.200" 2> "$work/$model.200.err"
    check "$model: 200 steps, no prompt" same_text "$data/expected/run_t0_n200_noprompt.stdout.txt" "$work/$model.200"
    check "$model: tok/s on stderr only" grep -q '^achieved tok/s: ' "$work/$model.200.err"
    "$bin/svla-generate" --model "$work/$model.svm" --steps 256 --temperature 0 > "$work/$model.256" 2> /dev/null
    check "$model: 256 steps, no prompt" same_text "$data/expected/run_t0_n256_noprompt.stdout.txt" "$work/$model.256"
    "$bin/svla-generate" --model "$work/$model.svm" --prompt "Once upon a time" --steps 64 --temperature 0 > "$work/$model.64" 2> /dev/null
    check "$model: 64 steps, prompt 'Once upon a time'" same_text "$data/expected/run_t0_n64_prompt_once_upon_a_time.stdout.txt" "$work/$model.64"
done
# The image read into huge pages (Residency::kHugePages) gives the same text; a bad value is refused.
"$bin/svla-generate" --model "$work/bin.svm" --steps 200 --temperature 0 --residency huge-pages > "$work/huge.200" 2> /dev/null
check "--residency huge-pages: same 200 steps" same_text "$data/expected/run_t0_n200_noprompt.stdout.txt" "$work/huge.200"
check "--residency ram: refused" bash -c "! '$bin/svla-generate' --model '$work/bin.svm' --steps 2 --residency ram 2> /dev/null"
# Sampling: a seed fixes the text; top-p and temperature are accepted as run.c accepts them.
"$bin/svla-generate" --model "$work/bin.svm" --steps 100 --temperature 1.0 --topp 0.9 --seed 42 > "$work/s1" 2> /dev/null
"$bin/svla-generate" --model "$work/bin.svm" --steps 100 --temperature 1.0 --topp 0.9 --seed 42 > "$work/s2" 2> /dev/null
"$bin/svla-generate" --model "$work/bin.svm" --steps 100 --temperature 1.0 --topp 0.9 --seed 43 > "$work/s3" 2> /dev/null
check "sampling: same seed, same text" cmp -s "$work/s1" "$work/s2"
check "sampling: other seed, other text" bash -c "! cmp -s '$work/s1' '$work/s3'"
# svla-inspect shows metadata, tensors and the memory plan for a context length.
"$bin/svla-inspect" "$work/bin.svm" --context 128 > "$work/inspect" 2>&1
check "inspect: metadata" grep -q 'rope.layout .*"interleaved"' "$work/inspect"
check "inspect: tensors" grep -q 'model.layers.4.mlp.down_proj.weight *f32 *\[64, 172\]' "$work/inspect"
check "inspect: memory plan" grep -q 'kv_cache *160.00 KiB' "$work/inspect"
# Refusals are clear and non-zero.
head -c 1000 "$data/stories260K.bin" > "$work/cut.bin"
"$bin/svla-convert" --llama2c "$work/cut.bin" --tokenizer "$data/tok512.bin" -o "$work/cut.svm" 2> "$work/cut.err"
check "convert refuses a truncated checkpoint" grep -q 'is 1000 bytes; a version-0 checkpoint with this header' "$work/cut.err"
head -c 500000 "$work/bin.svm" > "$work/cut.svm"
"$bin/svla-generate" --model "$work/cut.svm" --temperature 0 > /dev/null 2> "$work/cut2.err"
check "generate refuses a truncated image" grep -q 'truncated or appended to' "$work/cut2.err"
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
