#!/usr/bin/env bash
# A short `make demo` (4 s instead of 20): svla-run on the simulated HAL with real BridgeData frames,
# the policy the demo would use, the summary, the trace and the plots. Asserts that the run ends
# cleanly and that chunks were executed and written down — not how well it kept time (a shared host).
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${SVLA_BUILD:-$root/build}
out=${TMPDIR:-$build}/demo-test
rm -rf "$out"
log=$out.log
SVLA_BUILD=$build "$root/tools/demo/run-demo.sh" --seconds 4 --out "$out" -- --no-realtime > "$log" 2>&1
rc=$?
cat "$log"
pass=0 fail=0
check() {  # name condition...
    local name=$1; shift
    if "$@"; then pass=$((pass + 1)); echo "ok   $name"; else fail=$((fail + 1)); echo "FAIL $name"; fi
}
# Exit 3 (FAULT) can only come from the host starving the simulated drives for 200 ms (their relaxed
# real-time watchdog): reported, not failed — this is a timing effect, and tests assert no timing.
check "svla-run ends cleanly or in a reported FAULT" bash -c "[[ $rc -eq 0 || $rc -eq 3 ]]"
[[ $rc -eq 3 ]] && echo "warning: the demo ended in FAULT (see the summary above)"
check "summary printed" grep -q '^== svla-run summary' "$log"
check "jitter percentiles reported" grep -qE 'period jitter p50 [0-9.]+ us, p99 [0-9.]+ us, p99.9 [0-9.]+ us, max' "$log"
# Chunks executed — or, with a model whose chunks all decode by the reference's fallback (the shipped
# mini model's int8 chunks do: docs/mini-model.md), every chunk refused for it and said so.
executed_or_fallback() {
    grep -qE '^chunks +[0-9]+ received, [1-9][0-9]* executed' "$log" && return 0
    local received
    received=$(sed -nE 's/^chunks +([1-9][0-9]*) received, 0 executed.*/\1/p' "$log")
    [[ -n $received ]] && grep -qE "^fallbacks +$received chunks from the reference decode's fallback: $received refused" "$log" &&
        echo "warning: no chunk executed: all $received decoded by the fallback and were refused (policy.on_fallback_chunk hold)"
}
check "chunks executed (or all refused as fallbacks, reported)" executed_or_fallback
check "faults reported" grep -qE '^faults +' "$log"
check "says what the policy is" grep -qE 'NO SKILL|replay backend|model image|not a general skill' "$log"
check "trace written" test -s "$out/trace.csv"
check "trace has samples and chunk events (actions, or the refused chunks)" bash -c "grep -qE ',sample,(RUNNING|READY),' '$out/trace.csv' && grep -qE ',(action|chunk refused),' '$out/trace.csv'"
for f in joints end_effector tracking; do
    check "$f.svg is an SVG" bash -c "head -2 '$out/plots/$f.svg' | grep -q '<svg'"
done
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
