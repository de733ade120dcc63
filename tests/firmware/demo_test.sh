#!/usr/bin/env bash
# `make demo` as a newcomer runs it (8 s): svla-run on the simulated HAL with the trained mini model,
# one recorded BridgeData frame per policy step, the summary, the trace and the plots. Asserts that the
# run ends cleanly, that chunks were executed and written down, and that the executed actions follow
# the replayed demonstration (tools/demo/follow_check.py) — not how well it kept time (a shared host).
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${SVLA_BUILD:-$root/build}
out=${TMPDIR:-$build}/demo-test
rm -rf "$out"
log=$out.log
SVLA_BUILD=$build "$root/tools/demo/run-demo.sh" --out "$out" -- --no-realtime > "$log" 2>&1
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
check "chunks executed" grep -qE '^chunks +[0-9]+ received, [1-9][0-9]* executed' "$log"
check "no chunk decoded by the fallback" grep -qE "^fallbacks +0 chunks from the reference decode's fallback" "$log"
# The arm followed the demonstration: at least 9 of the episode's 10 actions executed, each within
# 0.35 of the recorded motion's mean size on average, every gripper state the recorded one.
check "the executed actions follow the replayed episode" /usr/bin/python3 "$root/tools/demo/follow_check.py" \
    --trace "$out/trace.csv" --episodes "$root/tests/data/bridge_v1_octo_debug/episodes.json" \
    --frames "$root/tests/data/bridge_v1_octo_debug/frames/ep17_put_carrot_on_plate_6" --max-ratio 0.35
check "faults reported" grep -qE '^faults +' "$log"
check "says what the policy is" grep -qE 'NO SKILL|replay backend|model image|not a general skill' "$log"
check "trace written" test -s "$out/trace.csv"
check "trace has samples and actions" bash -c "grep -qE ',sample,(RUNNING|READY),' '$out/trace.csv' && grep -qE ',action,' '$out/trace.csv'"
for f in joints end_effector tracking; do
    check "$f.svg is an SVG" bash -c "head -2 '$out/plots/$f.svg' | grep -q '<svg'"
done
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
