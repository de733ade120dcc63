#!/usr/bin/env bash
# svla-run in real time on the simulated HAL with a synthetic bridge-tiny model that carries a VQ
# decoder (svla-convert --synthetic bridge-tiny --vq-decoder), the local backend and real BridgeData
# frames, with the planner worker off and on, alternately, in the same conditions (issue 13,
# acceptance 3). Checks that both runs end cleanly and that the planner's run foresees frames (JPEGs
# in planner.save_dir, counted in the summary) while the other has no planner; prints the control
# loop's figures of both (jitter, deadline misses) — measured, never asserted: this machine is shared.
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${SVLA_BUILD:-$root/build}
work=$(mktemp -d)
trap '[[ -n ${SVLA_KEEP_WORK:-} ]] || rm -rf "$work"' EXIT
frames=$root/tests/data/bridge_v1_octo_debug/frames
seconds=${SVLA_PLANNER_RUN_SECONDS:-3}
rounds=${SVLA_PLANNER_RUN_ROUNDS:-1}  # more rounds for steadier figures (docs/planner.md used 3)
cpu=${SVLA_PLANNER_RUN_CONTROL_CPU:-}   # control.cpu for both runs (the planner then keeps off that CPU)
pass=0 fail=0
check() {  # name condition...
    local name=$1; shift
    if "$@"; then pass=$((pass + 1)); echo "ok   $name"; else fail=$((fail + 1)); echo "FAIL $name"; fi
}
model=$work/bridge-tiny-vqdec.svm
"$build/bin/svla-convert" --synthetic bridge-tiny --vq-decoder --data "$root/tests/data" -o "$model" > "$work/convert.log" 2>&1 ||
    { cat "$work/convert.log"; echo "0 passed, 1 failed"; exit 1; }
config() {  # planner: true|false
    echo "control: {rate_hz: 1000, action_period_ms: 200, realtime: best_effort, home_on_start: false${cpu:+, cpu: $cpu}}"
    echo "policy: {backend: local, model: $model, instruction: \"put carrot on plate\"}"
    echo "action: {convention: bridge}"
    echo "hal: {kind: sim}"
    echo "cameras:"
    echo "  - {name: front, source: directory, path: $frames/ep17_put_carrot_on_plate_6, fps: 5, loop: true}"
    echo "safety: {workspace: {min: [0.20, -0.35, 0.10], max: [0.75, 0.35, 0.70]}, chunk_max_age_ms: 5000, camera_timeout_ms: 5000}"
    echo "planner: {enabled: $1, frames: 1, every_s: 1, save_dir: $work/foresight}"
}
config false > "$work/off.yaml"
config true > "$work/on.yaml"
echo "load: $(uptime)"
for round in $(seq "$rounds"); do
    for mode in off on; do
        log=$work/$mode-$round.log
        "$build/bin/svla-run" --config "$work/$mode.yaml" --seconds "$seconds" > "$log" 2>&1
        rc=$?
        check "planner $mode, round $round: ends cleanly (rc $rc)" bash -c "[[ $rc -eq 0 ]]"
        check "planner $mode, round $round: control summary" grep -qE '^control +[0-9]+ cycles' "$log"
        if [[ $mode == on ]]; then
            check "planner on, round $round: frames foreseen, none failed" grep -qE '^planner +[1-9][0-9]* plans, 0 failed, [1-9]' "$log"
        else
            check "planner off, round $round: no planner" bash -c "! grep -q '^planner ' '$log'"
        fi
        echo "figures planner $mode round $round: $(grep -E '^control' "$log" | sed 's/^control *//')"
        grep -E '^ +worst cycle' "$log" | sed "s/^ */figures planner $mode round $round: /"
        grep -E '^planner |^ +page faults in plans' "$log" | sed "s/^ */figures planner $mode round $round: /"
        [[ $fail -gt 0 ]] && { echo "--- $log"; cat "$log"; }
    done
done
jpegs=$(ls "$work/foresight"/foresight_*.jpg 2>/dev/null | wc -l)
check "foresight JPEGs written ($jpegs)" bash -c "[[ $jpegs -ge 1 ]]"
first=$(ls "$work/foresight"/foresight_*.jpg 2>/dev/null | head -1)
check "a foresight is a JPEG" bash -c "[[ -n '$first' && \$(head -c 2 '$first' | od -An -tx1 | tr -d ' ') == ffd8 ]]"
echo "load: $(uptime)"
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
