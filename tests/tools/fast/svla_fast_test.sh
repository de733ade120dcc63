#!/usr/bin/env bash
# svla-fast and svla-text on the command line: golden encode/decode, and an invalid sequence gives an error
# message and a non-zero exit. Ends with "N passed, N failed".
set -uo pipefail
root=$(cd "$(dirname "$0")/../../.." && pwd)
bin=${SVLA_BUILD:-$root/build}/bin
data=$root/tests/data/fast_tokenizers
passed=0 failed=0
check() {  # name, then a command that must succeed
    local name=$1; shift
    if "$@"; then passed=$((passed + 1)); echo "PASS $name"; else failed=$((failed + 1)); echo "FAIL $name"; fi
}

# FAST+ golden chunk (tests/data/fast_tokenizers/golden_vectors.json) -> its 21 ids.
chunk='[[-0.1,0.380414,0.599744,0.455278,0.064976,-0.304081,1.0],[0.105739,0.497658,0.557376,0.278997,-0.138289,-0.411032,1.0],[0.286531,0.548497,0.447423,0.074948,-0.31266,-0.449954,1.0],[0.420454,0.526765,0.283218,-0.132125,-0.436994,-0.416129,1.0],[0.49127,0.435098,0.084672,-0.317115,-0.496215,-0.313659,1.0],[0.490392,0.28461,-0.124141,-0.45759,-0.483142,-0.154967,-1.0],[0.417926,0.09355,-0.317902,-0.536518,-0.39936,0.040702,-1.0],[0.282659,-0.114917,-0.473115,-0.544328,-0.255029,0.249625,-1.0],[0.100993,-0.315512,-0.570961,-0.480073,-0.067649,0.446468,-1.0],[-0.105044,-0.483913,-0.599576,-0.351544,0.140059,0.607363,-1.0]]'
ids='[1431,438,1008,257,308,334,952,317,405,1199,402,1115,258,268,246,767,296,258,1498,1879,1926]'
out=$(echo "$chunk" | "$bin/svla-fast" encode --tokenizer "$data/fast")
check "encode golden" test "$out" = "$ids"

dec=$(echo "$ids" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7)
rows=$(echo "$dec" | grep -o '\],\[' | wc -l)
check "decode golden gives 10 rows" test "$rows" = 9
coef=$(echo "$ids" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 --coefficients)
check "decode --coefficients starts with q = 362 - 354" test "${coef:0:7}" = "[[8,6,0"

# A dangling lead byte (id 129 = 0xC5) at the end: an error, not a huge action.
err=$(echo "[1431,438,129]" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 2>&1 >/dev/null)
rc=$?
check "invalid sequence exits non-zero" test $rc -ne 0
check "invalid sequence is named" grep -q "dangling-lead-byte" <<< "$err"
out=$(echo "[1431,438,129]" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 2>/dev/null)
check "invalid sequence prints an error object" test "$out" = '{"error":"dangling-lead-byte"}'

short='[1431,438,1008,257,308,334,952,317,405,1199,402,1115,258,268,246,767,296,258,1498,1879]'
echo "$short" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 > /dev/null 2>&1
check "short sequence is an error by default" test $? -ne 0
out=$(echo "$short" | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 --relaxed --coefficients)
# The last id held the last code point (coefficient [9][6] = 5); --relaxed pads it with 0, like UniVLA.
check "short sequence pads with zeros under --relaxed" test "${out: -16}${coef: -4}" = "[0,0,0,0,0,0,0]],5]]"

echo '[2048]' | "$bin/svla-fast" decode --tokenizer "$data/fast" --horizon 10 --dim 7 > /dev/null 2>&1
check "unknown id exits non-zero" test $? -ne 0
"$bin/svla-fast" decode --tokenizer /nonexistent --horizon 10 --dim 7 < /dev/null > /dev/null 2>&1
check "missing tokenizer folder exits non-zero" test $? -ne 0
echo '[[1,2],[3]]' | "$bin/svla-fast" encode --tokenizer "$data/fast" > /dev/null 2>&1
check "ragged chunk exits non-zero" test $? -ne 0

text=$(printf '"put carrot on plate"\n"<|extra_198|>"\n' | "$bin/svla-text" encode --ranks "$root/tests/data/qwen_tiktoken/qwen.tiktoken")
check "svla-text encode" test "$text" = $'[628,74194,389,11968]\n[151844]'
back=$(echo '[628,74194,389,11968]' | "$bin/svla-text" decode --ranks "$root/tests/data/qwen_tiktoken/qwen.tiktoken")
check "svla-text decode" test "$back" = '"put carrot on plate"'

echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
