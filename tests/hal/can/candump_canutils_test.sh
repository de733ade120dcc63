#!/usr/bin/env bash
# A candump log recorded during the simulated bring-up and motion is read by Debian's can-utils:
# log2asc converts it, and every frame in the ASC output matches the frame in the log.
set -uo pipefail
build=${SVLA_BUILD:?SVLA_BUILD}
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../../.." && pwd)}
out=$build/hal-logs
mkdir -p "$out"
log=$out/canutils-bringup.log
asc=$out/canutils-bringup.asc
passed=0 failed=0
check() {  # name, command...
    local name=$1; shift
    if "$@"; then passed=$((passed + 1)); echo "ok   $name"; else failed=$((failed + 1)); echo "FAIL $name"; fi
}

. "$(dirname "$0")/../../support/peer.sh"
if ! command -v log2asc > /dev/null; then peer_missing "can-utils is not installed (tools/deps/install.sh test)"; fi
if [[ ! -x $build/bin/svla-can-bringup ]]; then echo "$build/bin/svla-can-bringup is missing (make builds it)"; exit 1; fi

# 0.05 rad out and back in 0.5 s: inside the acceleration and jerk limits the HAL checks.
check "record bring-up and motion" \
    "$build/bin/svla-can-bringup" --sim --config "$root/hal/arm/config/franka_sim.yaml" --enable --move 0.05 \
    --seconds 0.5 --log "$log"
frames=$(wc -l < "$log")
echo "log: $frames frames"
check "log holds the bring-up (NMT reset node to all) and SYNCs" \
    bash -c "grep -q ' sim0 000#8100$' '$log' && [ \$(grep -c ' sim0 080#$' '$log') -gt 500 ]"
check "log2asc reads it" log2asc -I "$log" -O "$asc" sim0
check "ASC has one line per frame" \
    bash -c "[ \$(grep -cE '^ +[0-9]+\.[0-9]+ 1 ' '$asc') -eq $frames ]"
# Every frame: id, length and bytes agree between candump and ASC, and time stamps are relative
# to the first frame.
check "every frame matches" /usr/bin/python3 - "$log" "$asc" <<'PY'
import sys
log, asc = sys.argv[1], sys.argv[2]
frames = []
for line in open(log):
    t, iface, fr = line.split()
    ident, data = fr.split('#', 1)
    frames.append((float(t.strip('()')), int(ident, 16), bytes.fromhex(data)))
rows = []
for line in open(asc):
    p = line.split()
    if len(p) >= 5 and p[1] == '1' and p[3] == 'Rx':
        n = int(p[5])
        rows.append((float(p[0]), int(p[2].rstrip('x'), 16), bytes(int(b, 16) for b in p[6:6 + n])))
assert len(rows) == len(frames), (len(rows), len(frames))
t0 = frames[0][0]
for i, ((t, i1, d1), (ta, i2, d2)) in enumerate(zip(frames, rows)):
    assert i1 == i2 and d1 == d2, (i, hex(i1), d1.hex(), hex(i2), d2.hex())
    assert abs((t - t0) - ta) < 2e-6, (i, t - t0, ta)
print(f"{len(frames)} frames agree")
PY
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
