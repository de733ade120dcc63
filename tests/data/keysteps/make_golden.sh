#!/usr/bin/env bash
# Regenerates golden/<name>/ for every run in parity_runs.tsv with StructVLA's own extractors.
#
#   STRUCTVLA=/path/to/structvla/tools/structured_frames tests/data/keysteps/make_golden.sh
#
# STRUCTVLA is a folder holding structured_frames_extract.py and extract_real_robot.py from
# wm-planner/structvla (see README.md for the version used); they are run with Debian's python3
# (python3-numpy, python3-pandas, python3-tqdm). Only their outputs are kept here.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
data=$(cd "$here/.." && pwd)
ref=${STRUCTVLA:?set STRUCTVLA to the folder with the reference scripts}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
while IFS=$'\t' read -r name svla_input ref_input pickle_opts norm svla_args script ref_args; do
    [[ -z $name || $name == \#* ]] && continue
    pkl=$work/$name.pkl
    opts=()
    [[ $pickle_opts != - ]] && opts+=("$pickle_opts")
    [[ $norm != - ]] && opts+=(--norm-stats "$data/$norm")
    /usr/bin/python3 "$here/episodes_to_pickle.py" --in "$data/$ref_input" --out "$pkl" "${opts[@]}"
    # shellcheck disable=SC2086
    (cd "$work" && /usr/bin/python3 "$ref/$script" --dataset "$name.pkl" --out_dir "out_$name" $ref_args > "$name.log" 2>&1)
    mkdir -p "$here/golden/$name"
    for f in triplets_manifest.csv keysteps.csv; do
        [[ -f $work/out_$name/$f ]] && cp "$work/out_$name/$f" "$here/golden/$name/$f"
    done
    echo "$name: $(ls "$here/golden/$name")"
done < "$here/parity_runs.tsv"
