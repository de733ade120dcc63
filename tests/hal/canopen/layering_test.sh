#!/usr/bin/env bash
# The HAL's layers point down (issue 15 item 4): hal/arm uses hal/canopen and hal/can; hal/canopen
# uses hal/can; neither includes anything above it. A protocol type (the CiA 402 DriveState) lives
# with the protocol, in hal/canopen/drive_state.h.
# svla-test: cross
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../../.." && pwd)}
passed=0 failed=0
check() {  # name, forbidden include prefix, folder
    local name=$1 pattern=$2 dir=$3
    local hits
    hits=$(grep -rnE "#include \"($pattern)" "$root/$dir" --include='*.h' --include='*.cpp' || true)
    if [[ -z $hits ]]; then passed=$((passed + 1)); echo "ok   $name"
    else failed=$((failed + 1)); echo "FAIL $name"; echo "$hits" | sed 's/^/    /'; fi
}
check "hal/canopen includes nothing of hal/arm, hal/sim, hal/dds, hal/camera" "hal/(arm|sim|dds|camera)/" hal/canopen
check "hal/can includes nothing of hal/canopen, hal/arm, hal/sim" "hal/(canopen|arm|sim)/" hal/can
check "hal includes nothing of firmware, runtime or tools" "(firmware|runtime|tools)/" hal
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
