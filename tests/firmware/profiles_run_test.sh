#!/usr/bin/env bash
# svla-run on the simulated HAL with each policy profile's synthetic image (libero-tiny, bridge-tiny,
# real-franka-tiny) and the local backend, in sync and async stepping: short runs that must end
# cleanly, execute chunks, run k = the profile's execute_actions (LIBERO/Bridge all K, real Franka 2)
# and say which stepping they used. Real BridgeData frames feed every camera (two views where the
# profile has two).
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
build=${SVLA_BUILD:-$root/build}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
frames=$root/tests/data/bridge_v1_octo_debug/frames
pass=0 fail=0
check() {  # name condition...
    local name=$1; shift
    if "$@"; then pass=$((pass + 1)); echo "ok   $name"; else fail=$((fail + 1)); echo "FAIL $name"; fi
}
for case in "libero-tiny libero 2 10" "bridge-tiny bridge 1 5" "real-franka-tiny bridge 2 2"; do
    read -r preset convention views k <<< "$case"
    model=$work/$preset.svm
    "$build/bin/svla-convert" --synthetic "$preset" --data "$root/tests/data" -o "$model" > /dev/null 2>&1 ||
        { check "$preset: svla-convert" false; continue; }
    for stepping in sync async; do
        cfg=$work/$preset-$stepping.yaml
        {
            echo "control: {rate_hz: 1000, action_period_ms: 200, realtime: false, home_on_start: false}"
            echo "policy: {backend: local, model: $model, instruction: \"put carrot on plate\", stepping: $stepping}"
            echo "action: {convention: $convention}"
            echo "hal: {kind: sim}"
            echo "cameras:"
            echo "  - {name: front, source: directory, path: $frames/ep17_put_carrot_on_plate_6, fps: 5, loop: true}"
            [[ $views -eq 2 ]] && echo "  - {name: wrist, source: directory, path: $frames/ep04_put_carrot_on_plate_2, fps: 5, loop: true}"
            echo "safety: {workspace: {min: [0.20, -0.35, 0.10], max: [0.75, 0.35, 0.70]}, chunk_max_age_ms: 5000, camera_timeout_ms: 5000}"
        } > "$cfg"
        log=$work/$preset-$stepping.log
        "$build/bin/svla-run" --config "$cfg" --seconds 4 --no-realtime > "$log" 2>&1
        rc=$?
        check "$preset $stepping: ends cleanly (rc $rc)" bash -c "[[ $rc -eq 0 || $rc -eq 3 ]]"
        check "$preset $stepping: executes k = $k, $stepping stepping" grep -qE "executing k = $k per chunk, $stepping" "$log"
        check "$preset $stepping: chunks executed" grep -qE '^chunks +[0-9]+ received, [1-9][0-9]* executed' "$log"
        check "$preset $stepping: fallbacks counted" grep -qE '^fallbacks +[0-9]+ chunks' "$log"
        [[ $fail -gt 0 ]] && { echo "--- $log"; cat "$log"; }
    done
done
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
