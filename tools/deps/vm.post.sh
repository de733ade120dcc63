#!/usr/bin/env bash
# The kernel for the SocketCAN VM test (docs/robot-io.md §3.2): Debian's own distribution kernel, whose
# config has CONFIG_CAN, CAN_RAW, CAN_DEV and CAN_VCAN as modules. The package behind
# linux-image-amd64 is fetched with `apt-get download` and unpacked with `dpkg -x` — never
# installed — and only what the VM needs is kept, under build/vm/kernel/:
#   vmlinuz, can.ko, can-raw.ko, can-dev.ko, vcan.ko, VERSION
# A second run finds them there and does nothing.
#   tools/deps/vm.post.sh [--check]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
dest=$root/build/vm/kernel
want=(vmlinuz can.ko can-raw.ko can-dev.ko vcan.ko VERSION)
have=1
for f in "${want[@]}"; do [[ -s $dest/$f ]] || have=0; done
if [[ $have == 1 ]]; then exit 0; fi
[[ $(uname -m) == x86_64 ]] || { echo "svla: the SocketCAN VM test needs an x86-64 host" >&2; exit 0; }

pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | sed -n 's/^ *Depends: \(linux-image-[0-9].*-amd64\)$/\1/p' | head -1)
if [[ -z $pkg ]]; then
    echo "svla: cannot find the kernel package behind linux-image-amd64 (apt-get update first?)" >&2
    exit 1
fi
work=$(mktemp -d "${TMPDIR:-/tmp}/svla-vm-kernel.XXXXXX")
chmod 755 "$work"  # apt-get download hands the file to the _apt user
trap 'rm -rf "$work"' EXIT
echo "svla: fetching $pkg for the SocketCAN VM test (apt-get download, dpkg -x; not installed)"
(cd "$work" && apt-get download -qq "$pkg")
dpkg -x "$work"/linux-image-*.deb "$work/x"
version=$(ls "$work/x/lib/modules" | head -1)
mods=$work/x/lib/modules/$version/kernel
mkdir -p "$dest"
cp "$work/x/boot/vmlinuz-$version" "$dest/vmlinuz"
for m in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
    name=$(basename "$m")
    if [[ -f $mods/$m.ko ]]; then cp "$mods/$m.ko" "$dest/$name.ko"
    elif [[ -f $mods/$m.ko.xz ]]; then xz -dc "$mods/$m.ko.xz" > "$dest/$name.ko"
    elif [[ -f $mods/$m.ko.zst ]]; then zstd -qdc "$mods/$m.ko.zst" > "$dest/$name.ko"
    else echo "svla: $pkg has no $m.ko" >&2; exit 1
    fi
done
grep -E '^CONFIG_CAN(_RAW|_DEV|_VCAN)?=' "$work/x/boot/config-$version" > "$dest/config-can" || true
echo "$pkg $version" > "$dest/VERSION"
echo "svla: VM kernel $version in build/vm/kernel/"
