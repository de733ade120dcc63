#!/usr/bin/env bash
# Installs what svla needs, from Debian's packages (and npm for three test peers).
#
#   tools/deps/install.sh [--check] GROUP...     GROUP: build test cross fuzz vm all
#
# Each GROUP is a list in tools/deps/GROUP.packages; a GROUP may also have a post-install step
# (tools/deps/GROUP.post.sh) for what is not a Debian package: the npm peers, the arm64 sysroot, the
# kernel for the SocketCAN VM. Without --check it installs everything missing. With --check it does
# nothing when all is present, installs what is missing when run as root, and otherwise prints the
# command to run and fails. It always prints what it installs.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
check=0
if [[ ${1:-} == --check ]]; then check=1; shift; fi
groups=("$@")
[[ ${#groups[@]} -gt 0 ]] || groups=(all)
if [[ ${groups[0]} == all ]]; then groups=(build test cross fuzz vm); fi

missing=()
for g in "${groups[@]}"; do
    f="$here/$g.packages"
    [[ -f $f ]] || continue
    while read -r pkg; do
        [[ -z $pkg || $pkg == \#* ]] && continue
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
            missing+=("$pkg")
        fi
    done < "$f"
done

if [[ ${#missing[@]} -gt 0 ]]; then
    if [[ $(id -u) -ne 0 ]]; then
        echo "svla: missing Debian packages: ${missing[*]}" >&2
        echo "svla: run as root: tools/deps/install.sh ${groups[*]}   (or: apt-get install ${missing[*]})" >&2
        exit 1
    fi
    echo "svla: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    echo "svla: installed ${#missing[@]} packages"
fi

for g in "${groups[@]}"; do
    post="$here/$g.post.sh"
    if [[ -x $post ]]; then "$post" $([[ $check == 1 ]] && echo --check); fi
done
exit 0
