#!/usr/bin/env bash
# svla-test: cross
# svla-keysteps on the command line: usage errors, flag spellings, --stats, and the VLM commands'
# exit statuses.
set -uo pipefail
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../../.." && pwd)}
build=${SVLA_BUILD:-$root/build}
bin=$build/bin/svla-keysteps
# A cross build's binary runs under qemu-user, as tests/run.sh runs the cross GoogleTest binaries.
arch=$(cat "$build/.arch" 2>/dev/null || uname -m)
if [[ $arch != "$(uname -m)" ]]; then
    export QEMU_LD_PREFIX=/usr/$arch-linux-gnu LD_LIBRARY_PATH=$root/build/sysroot-$arch/usr/lib/$arch-linux-gnu
    qemu=(qemu-$arch-static -cpu max)
else
    qemu=()
fi
svla_keysteps() { "${qemu[@]}" "$bin" "$@"; }
data=$root/tests/data
bridge=$data/bridge_v1_octo_debug/episodes.json
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0 fail=0
check() {  # name, condition (a command)
    if eval "$2"; then pass=$((pass + 1)); else echo "FAIL $1"; fail=$((fail + 1)); fi
}
status() { "$@" > "$tmp/out" 2> "$tmp/err"; echo $?; }

check "no arguments is a usage error" '[[ $(status svla_keysteps) == 2 ]]'
check "unknown command" '[[ $(status svla_keysteps frobnicate) == 2 ]]'
check "presets lists every parameter" '[[ $(status svla_keysteps presets) == 0 ]] && grep -q "still_relax_ratio" "$tmp/out"'
check "extract needs --in" '[[ $(status svla_keysteps extract --preset simpler --out "$tmp/x") == 2 ]]'
check "unknown flag" '[[ $(status svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/x" --no-such-flag 1) == 2 ]]'
check "unknown preset" '[[ $(status svla_keysteps extract --preset other --in "$bridge" --out "$tmp/x") == 1 ]] && grep -q "unknown preset" "$tmp/err"'
check "bad parameter value names the flag" \
    '[[ $(status svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/x" --still_min_gap abc) == 1 ]] && grep -q "still_min_gap" "$tmp/err"'
check "missing input file" '[[ $(status svla_keysteps extract --preset simpler --in "$tmp/none.json" --out "$tmp/x") == 1 ]] && grep -q "cannot open" "$tmp/err"'
check "--stats reports throughput" \
    '[[ $(status svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/s" --stats) == 0 ]] && grep -q "throughput:" "$tmp/err" && grep -q "extractor alone:" "$tmp/err" && grep -q "rules fired:" "$tmp/err"'

# --name value, --name=value, dashes and underscores are the same flag.
svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/a" --still_min_gap 3 2> /dev/null
svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/b" --still-min-gap=3 2> /dev/null
svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/c" 2> /dev/null
check "flag spellings agree" 'cmp -s "$tmp/a/triplets_manifest.csv" "$tmp/b/triplets_manifest.csv"'
check "the flag changes the result" '! cmp -s "$tmp/a/triplets_manifest.csv" "$tmp/c/triplets_manifest.csv"'
svla_keysteps extract --preset simpler --in "$bridge" --out "$tmp/n" --no_still_keys 2> /dev/null
check "a boolean flag alone means true" '! grep -q ",still," "$tmp/n/triplets_manifest.csv" && grep -q ",still," "$tmp/s/triplets_manifest.csv"'

# VLM: requests, then one valid and one refused response.
check "vlm-request writes one file per episode" \
    '[[ $(status svla_keysteps vlm-request --csv "$tmp/s/triplets_manifest.csv" --in "$bridge" --out "$tmp/req") == 0 ]] && [[ $(ls "$tmp/req" | wc -l) == 25 ]]'
mkdir -p "$tmp/resp"
echo '{"filtered_ok": true, "problems": [], "kept_rows": [0]}' > "$tmp/resp/episode_0.json"
check "vlm-apply with valid responses exits 0" \
    '[[ $(status svla_keysteps vlm-apply --csv "$tmp/s/triplets_manifest.csv" --responses "$tmp/resp" --out "$tmp/f.csv") == 0 ]]'
echo '{"filtered_ok": true, "problems": [], "kept_rows": [5]}' > "$tmp/resp/episode_1.json"
check "vlm-apply with a refused response exits 3 and keeps every row" \
    '[[ $(status svla_keysteps vlm-apply --csv "$tmp/s/triplets_manifest.csv" --responses "$tmp/resp" --out "$tmp/f.csv") == 3 ]] && cmp -s "$tmp/f.csv" "$tmp/s/triplets_manifest.csv" && grep -q "row_not_a_candidate" "$tmp/f.csv.report.json"'
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
