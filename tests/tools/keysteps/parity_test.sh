#!/usr/bin/env bash
# svla-test: cross
# svla-keysteps against StructVLA's own extractors. For every run in tests/data/keysteps/parity_runs.tsv
# (BridgeData episodes in three input forms, raw and normalised; long synthetic episodes; presets and
# flag overrides) the CSV svla writes must equal, byte for byte, the one the reference wrote
# (tests/data/keysteps/golden/<run>/, produced by tests/data/keysteps/make_golden.sh). Then, per logic,
# every rule must have decided something in at least one run (summary.json "rules_fired").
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
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
[[ -f $bin ]] || { echo "no $bin"; exit 1; }

pass=0 fail=0
declare -A fired
while IFS=$'\t' read -r name svla_input _ref_input _pickle norm svla_args _script _ref_args; do
    [[ -z $name || $name == \#* ]] && continue
    out=$tmp/$name
    extra=()
    [[ $norm != - ]] && extra+=(--norm-stats "$data/$norm")
    # shellcheck disable=SC2086
    if ! svla_keysteps extract $svla_args --in "$data/$svla_input" --out "$out" "${extra[@]}" 2> "$tmp/$name.log"; then
        echo "FAIL $name: svla-keysteps failed: $(tail -1 "$tmp/$name.log")"
        fail=$((fail + 1))
        continue
    fi
    csv=triplets_manifest.csv
    [[ -f $data/keysteps/golden/$name/keysteps.csv ]] && csv=keysteps.csv
    rows=$(grep -oE '"(triplets|total_extracted_frames)": [0-9]+' "$out/summary.json" | grep -oE '[0-9]+$')
    if cmp -s "$data/keysteps/golden/$name/$csv" "$out/$csv"; then
        echo "PASS $name: $csv identical to the reference ($rows rows)"
        pass=$((pass + 1))
    else
        echo "FAIL $name: $csv differs from the reference:"
        diff "$data/keysteps/golden/$name/$csv" "$out/$csv" | head -8
        fail=$((fail + 1))
    fi
    logic=$(grep -oE '"logic": "[a-z]+"' "$out/summary.json" | head -1 | grep -oE '[a-z]+"$' | tr -d '"')
    rules=$(grep -oE '"rules_fired": \{[^}]*\}' "$out/summary.json" | sed 's/.*{//; s/}//; s/[" ]//g' | tr ',' '\n')
    while IFS=: read -r rule n; do
        [[ -n $rule ]] && fired[$logic.$rule]=$(( ${fired[$logic.$rule]:-0} + n ))
    done <<< "$rules"
done < "$data/keysteps/parity_runs.tsv"

common="binarize_gt05 binarize_gt0_fallback binarize_sign_fallback binarize_no_change min_changes_dropped
  settle_window_found settle_window_missing flip_motion_onset flip_no_onset_last_still flip_scan_stopped_by_regrip
  short_flip_rejected short_flip_kept still_accepted still_rejected_min_gap still_rejected_gripper_change
  still_rejected_ratio still_rejected_window_max still_rejected_window_mean
  backfill_empty_mid backfill_empty_tail backfill_single_tail backfill_single_head backfill_no_valid_step"
declare -A expect=(
  [bridge]="$common flip_onset_clamped_to_settle flip_hysteresis_moved_keystep still_rejected_flip_guard"
  [libero]="$common cp_cluster_merged bad_cp_episode_skipped forced_cp_filter_skipped still_accepted_relaxed
            still_rejected_start_offset still_rejected_cp_guard"
  [real]="settle_window_found settle_window_missing flip_motion_onset flip_onset_clamped_to_settle
          flip_no_onset_last_still flip_hysteresis_moved_keystep flip_scan_stopped_by_regrip still_accepted
          still_rejected_min_gap still_rejected_flip_guard still_rejected_gripper_change still_rejected_ratio
          still_rejected_window_max still_rejected_window_mean real_flip_on_anchor real_still_on_taken_step
          gap_fill_midpoint gap_fill_two_anchors end_row"
)
for logic in bridge libero real; do
    missing=()
    line=""
    for rule in ${expect[$logic]}; do
        n=${fired[$logic.$rule]:-0}
        line+=" $rule=$n"
        [[ $n -gt 0 ]] || missing+=("$rule")
    done
    if [[ ${#missing[@]} -eq 0 ]]; then
        echo "PASS every $logic rule fired:$line"
        pass=$((pass + 1))
    else
        echo "FAIL $logic rules that never fired: ${missing[*]}"
        fail=$((fail + 1))
    fi
done
echo "$pass passed, $fail failed"
[[ $fail -eq 0 ]]
