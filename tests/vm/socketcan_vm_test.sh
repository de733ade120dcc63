#!/usr/bin/env bash
# Real SocketCAN in a VM (docs/robot-io.md §3.2): boots Debian's own kernel (build/vm/kernel/, fetched
# by tools/deps/vm.post.sh: apt-get download + dpkg -x, never installed) under qemu-system-x86_64
# without KVM, with a busybox initramfs that loads can, can-raw, can-dev and vcan, creates vcan0
# (classic, MTU 16) and vcan1 (CAN FD, MTU 72), and runs build/vm/svla-vm-tests — the SocketCAN backend, then the
# CANopen bring-up and fault tests with the simulated drives on the same vcan0. Then Debian's own
# can-utils replay a candump log of the simulated bring-up and motion onto vcan0 (canplayer) while
# candump records it: both count as two more tests inside the VM.
# Prints the inside-VM counts as "N passed, N failed"; exits 0 only when every test inside passed.
#   make test-vm     (runs this alone: tests/run.sh BUILD --only vm)
set -uo pipefail
build=${SVLA_BUILD:?SVLA_BUILD}
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
work=$build/vm
kernel=$root/build/vm/kernel
bin=$work/svla-vm-tests
start=$SECONDS

fail() { echo "socketcan_vm_test: $*"; echo "0 passed, 1 failed"; exit 1; }

[[ $(uname -m) == x86_64 ]] || { echo "the VM test needs an x86-64 host"; exit 77; }
[[ -x $bin ]] || fail "$bin is missing (make builds it for native x86-64 builds)"
for tool in qemu-system-x86_64 cpio gzip; do
    command -v "$tool" > /dev/null || fail "$tool is missing: tools/deps/install.sh vm"
done
busybox=$(command -v busybox || true)
[[ -n $busybox ]] && file -L "$busybox" | grep -q 'statically linked' || busybox=/bin/busybox
file -L "$busybox" 2>/dev/null | grep -q 'statically linked' || fail "no static busybox: tools/deps/install.sh vm (busybox-static)"
"$root/tools/deps/vm.post.sh" || fail "could not fetch the kernel (tools/deps/vm.post.sh)"
echo "kernel: $(cat "$kernel/VERSION"); $(tr '\n' ' ' < "$kernel/config-can")"

# The initramfs: busybox, the four modules, the test binary, /init.
initrd=$work/initrd
rm -rf "$initrd"
mkdir -p "$initrd"/{bin,dev,proc,sys,tmp,modules}
cp "$busybox" "$initrd/bin/busybox"
cp "$kernel"/{can,can-raw,can-dev,vcan}.ko "$initrd/modules/"
cp "$bin" "$initrd/svla-vm-tests"
# can-utils and the libc they need, and a log of the simulated robot (svla-can-bringup --sim).
canutils=0
if command -v canplayer > /dev/null && command -v candump > /dev/null && [[ -x $build/bin/svla-can-bringup ]]; then
    mkdir -p "$initrd/canutils" "$initrd/lib64" "$initrd/lib/x86_64-linux-gnu"
    cp "$(command -v canplayer)" "$(command -v candump)" "$initrd/bin/"
    for lib in $(ldd "$(command -v canplayer)" "$(command -v candump)" | grep -o '/[^ ]*' | sort -u); do
        mkdir -p "$initrd$(dirname "$lib")"
        cp -L "$lib" "$initrd$lib"
    done
    "$build/bin/svla-can-bringup" --sim --config "$root/hal/arm/config/franka_sim.yaml" --enable --move 0.05 \
        --seconds 0.5 --log "$initrd/canutils/sim.log" > "$work/bringup.log" 2>&1 && canutils=1
fi
cat > "$initrd/init" <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
# Dependency order: vcan needs can-dev; can-raw needs can.
for m in can can-raw can-dev vcan; do
    insmod /modules/$m.ko || echo "SVLA-VM: insmod $m.ko failed"
done
# vcan defaults to the CAN FD MTU; vcan0 plays a classic CAN interface (MTU 16), vcan1 an FD one.
ip link add dev vcan0 type vcan && ip link set vcan0 mtu 16 && ip link set up vcan0
ip link add dev vcan1 type vcan && ip link set vcan1 mtu 72 && ip link set up vcan1
ip -details link show vcan0 | head -3
echo "SVLA-VM: running tests"
/svla-vm-tests --gtest_color=no
echo "SVLA-VM-EXIT: $?"
if [ -f /canutils/sim.log ]; then
    candump -L -r 8000000 vcan0 > /tmp/replayed.log &  # a big receive buffer: the emulated CPU is slow
    dump=$!
    sleep 1
    canplayer -I /canutils/sim.log vcan0=sim0
    echo "SVLA-VM-CANPLAYER: $?"
    sleep 1
    kill $dump
    echo "SVLA-VM-CANDUMP: $(wc -l < /tmp/replayed.log) of $(wc -l < /canutils/sim.log) frames"
fi
poweroff -f
INIT
chmod +x "$initrd/init"
(cd "$initrd" && find . | cpio -o -H newc --quiet) | gzip -1 > "$work/initrd.gz" || fail "could not pack the initramfs"

console=$work/console.log
echo "booting qemu-system-x86_64 (no KVM) ..."
boot=$SECONDS
timeout 900 qemu-system-x86_64 -m 512 -smp 1 -cpu max -nographic -no-reboot -nodefaults -serial stdio \
    -kernel "$kernel/vmlinuz" -initrd "$work/initrd.gz" \
    -append "console=ttyS0 quiet panic=-1 loglevel=3" > "$console" 2>&1 < /dev/null
qrc=$?
vm_secs=$((SECONDS - boot))
tr -d '\r' < "$console" | sed -n '/SVLA-VM: running tests/,$p'

exit_line=$(tr -d '\r' < "$console" | sed -n 's/^SVLA-VM-EXIT: \([0-9]*\).*/\1/p' | tail -1)
passed=$(tr -d '\r' < "$console" | sed -n 's/^\[  PASSED  \] \([0-9]*\) tests\{0,1\}\..*/\1/p' | tail -1)
failed=$(tr -d '\r' < "$console" | sed -n 's/^\[  FAILED  \] \([0-9]*\) tests\{0,1\}, listed below:.*/\1/p' | tail -1)
passed=${passed:-0}
failed=${failed:-0}
# can-utils inside the VM: canplayer read and replayed our log; candump saw every frame of it.
if [[ $canutils == 1 ]]; then
    player=$(tr -d '\r' < "$console" | sed -n 's/^SVLA-VM-CANPLAYER: \([0-9]*\).*/\1/p' | tail -1)
    counts=$(tr -d '\r' < "$console" | sed -n 's/^SVLA-VM-CANDUMP: \([0-9]*\) of \([0-9]*\) frames.*/\1 \2/p' | tail -1)
    if [[ $player == 0 ]]; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "canplayer -I failed ($player)"; fi
    read -r seen total <<< "${counts:-0 1}"
    if [[ $seen == "$total" && $total -gt 1000 ]]; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "candump saw $seen of $total"; fi
else
    echo "can-utils or svla-can-bringup missing: the canplayer replay was not run"
fi
if [[ -z $exit_line ]]; then
    echo "socketcan_vm_test: the VM did not finish the tests (qemu exit $qrc); console in $console"
    tail -30 "$console"
    failed=$((failed + 1))
elif [[ $exit_line != 0 && $failed == 0 ]]; then
    failed=1
fi
echo "VM: boot and tests $vm_secs s (qemu exit $qrc), whole script $((SECONDS - start)) s"
echo "$passed passed, $failed failed"
[[ $failed -eq 0 && $exit_line == 0 ]]
