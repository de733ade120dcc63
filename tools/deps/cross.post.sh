#!/usr/bin/env bash
# Builds build/sysroot-aarch64: Debian's arm64 packages of tools/deps/cross-sysroot.list, downloaded
# with apt-get download and unpacked with dpkg -x (nothing is installed for arm64). Rebuilt when the
# list changes. With --check and no root, only reports.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
arch=aarch64 debarch=arm64
sysroot=$root/build/sysroot-$arch
list=$here/cross-sysroot.list
stamp=$sysroot/.list
if [[ -f $stamp ]] && cmp -s "$stamp" "$list"; then exit 0; fi
if [[ $(id -u) -ne 0 ]]; then
    echo "svla: the arm64 sysroot is missing or stale; run as root: tools/deps/install.sh cross" >&2
    exit 1
fi
echo "svla: building the arm64 sysroot in build/sysroot-$arch (Debian arm64 packages, unpacked)"
if ! dpkg --print-foreign-architectures | grep -qx "$debarch"; then
    dpkg --add-architecture "$debarch"
    apt-get update -qq
fi
pkgs=()
while read -r line; do
    line=${line%%#*}
    for p in $line; do
        if [[ $p == *:all ]]; then pkgs+=("${p%:all}"); else pkgs+=("$p:$debarch"); fi
    done
done < "$list"
dl=$(mktemp -d); chmod 755 "$dl"
if ! (cd "$dl" && apt-get download "${pkgs[@]}" >/dev/null 2>"$dl/err"); then
    apt-get update -qq
    (cd "$dl" && apt-get download "${pkgs[@]}" >/dev/null)
fi
rm -rf "$sysroot.tmp"; mkdir -p "$sysroot.tmp"
for deb in "$dl"/*.deb; do dpkg -x "$deb" "$sysroot.tmp"; done
rm -rf "$dl"
# What update-alternatives would have linked on an arm64 system: OpenBLAS (pthread flavour).
lib=$sysroot.tmp/usr/lib/$arch-linux-gnu inc=$sysroot.tmp/usr/include/$arch-linux-gnu
for f in libopenblas.so libopenblas.so.0 libblas.so libblas.so.3; do ln -sf "openblas-pthread/$f" "$lib/$f"; done
for f in cblas.h openblas_config.h; do ln -sf "openblas-pthread/$f" "$inc/$f"; done
rm -rf "$sysroot"; mv "$sysroot.tmp" "$sysroot"
cp "$list" "$stamp"
echo "svla: arm64 sysroot ready ($(du -sh "$sysroot" | cut -f1))"
