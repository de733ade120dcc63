#!/usr/bin/env bash
# make bench — one svla-bench run with everything the README's table reports:
#   the machine's limits (read bandwidth, int8 and fp32 peaks, 1 and 2 threads), every kernel at the
#   Emu3 shapes beside oneDNN and OpenBLAS, a whole decode step of a full-size (Emu3-8B shaped)
#   synthetic model beside its bandwidth roofline, and the StructVLA policy step: stage timings on the
#   small synthetic LIBERO model and per-layer prefill/decode figures of the full-size one.
# The synthetic images (random weights, made by svla-convert --synthetic) are kept in build/bench/;
# the full-size one is ~9 GB and takes a few minutes to write the first time.
#
#   tools/bench/run-bench.sh [--quick] [--no-models] [extra svla-bench arguments]
#   (--no-models: kernels and limits only)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
build=${SVLA_BUILD:-$root/build}
out=$build/bench
mkdir -p "$out"
models=1
args=()
for a in "$@"; do
    case $a in
        --no-models) models=0 ;;
        *) args+=("$a") ;;
    esac
done

make_model() {  # preset, file
    if [[ ! -s $2 ]]; then
        echo "run-bench.sh: svla-convert --synthetic $1 -o $2"
        "$build/bin/svla-convert" --synthetic "$1" --data "$root/tests/data" -o "$2.part"
        mv "$2.part" "$2"
    fi
}

if [[ $models == 1 ]]; then
    make_model libero-tiny "$out/libero-tiny.svm"
    make_model libero-8b "$out/libero-8b.svm"
    args+=(--decode "$out/libero-8b.svm" --policy "$out/libero-tiny.svm" --policy-layers "$out/libero-8b.svm" --data "$root/tests/data")
fi
exec "$build/bin/svla-bench" --json "$out/bench.json" "${args[@]}"
