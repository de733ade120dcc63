#!/usr/bin/env bash
# svla-can-bringup refuses what svla-run refuses (issue 14 items 4 and 8): a configuration the bus
# cannot carry (naming the rate that fits), a --move whose path leaves the joint limits or the
# workspace box (before any drive is enabled), and a --move on a real bus without the cell's box.
# Everything runs on the simulated robot or is refused before a CAN socket is opened.
set -uo pipefail
build=${SVLA_BUILD:?SVLA_BUILD}
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../../.." && pwd)}
tool=$build/bin/svla-can-bringup
out=$(mktemp -d "${TMPDIR:-/tmp}/svla-bringup-guards.XXXXXX")
trap 'rm -rf "$out"' EXIT
source "$root/tests/support/cli_check.sh"
if [[ ! -x $tool ]]; then echo "$tool is missing (make builds it)"; exit 1; fi

sed 's/period_us: 4000/period_us: 1000/; s/feedback_deadline_us: 3000/feedback_deadline_us: 700/' \
    "$root/hal/arm/config/franka_can0.yaml" > "$out/can0-1khz.yaml"
check "1 kHz on one 1 Mbit/s bus is refused, naming the rate that fits" \
    expect 1 "the highest rate that fits is 280 Hz" --config "$out/can0-1khz.yaml"
check "the shipped franka_can0.yaml passes the bus-load check (refused only for the missing box)" \
    expect 2 "needs the cell's workspace box" --config "$root/hal/arm/config/franka_can0.yaml" --enable --move 0.1
check "a path over the velocity limit is refused before enabling" \
    expect 1 "move refused before enabling" --sim --enable --move 1.5 --seconds 1
check "a path that leaves the workspace box is refused before enabling" \
    expect 1 "leaves the workspace box" --sim --enable --move 0.1 --seconds 1 --workspace 0.25,-0.35,0.05,0.32,0.35,0.70
check "a path inside the limits and box runs through the safety filter" \
    expect 0 "safety filter: " --sim --config "$root/hal/arm/config/franka_sim.yaml" --enable --move 0.1 --seconds 0.6 \
    --exec-config "$root/firmware/config/demo.yaml"
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
