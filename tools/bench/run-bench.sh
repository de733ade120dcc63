#!/usr/bin/env bash
# make bench — one svla-bench run with everything the README's table reports:
#   the machine's limits (read bandwidth, int8 and fp32 peaks, 1 and 2 threads), every kernel at the
#   Emu3 shapes beside oneDNN and OpenBLAS, a whole decode step of a full-size (Emu3-8B shaped)
#   synthetic model beside its bandwidth roofline, and the StructVLA policy step: stage timings on the
#   small synthetic LIBERO model and per-layer prefill/decode figures of the full-size one; and svla
#   beside llama.cpp (npm's node-llama-cpp, prebuilt; tools/bench/llamacpp_bench.h) on stories260K and
#   on a 2-layer Emu3-8B-shaped model, both as Q8_0 GGUF (tools/bench/gguf_q8.py) and their svla
#   int8-g32 conversions (the same blocks), prefill and decode at 1 and 2 threads.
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

make_llamacpp_pair() {  # gguf_q8.py arguments..., name: $out/NAME.gguf (Q8_0) and $out/NAME.svm (int8-g32)
    local name=${*: -1} gguf=$out/${*: -1}.gguf
    if [[ ! -s $gguf ]]; then
        echo "run-bench.sh: gguf_q8.py ${*:1:$#-1} -o $gguf"
        /usr/bin/python3 "$root/tools/bench/gguf_q8.py" "${@:1:$#-1}" -o "$gguf"
    fi
    if [[ ! -s $out/$name.svm || $out/$name.svm -ot $gguf ]]; then
        "$build/bin/svla-convert" --gguf "$gguf" --quant int8-g32 -o "$out/$name.svm.part"
        mv "$out/$name.svm.part" "$out/$name.svm"
    fi
}

if [[ $models == 1 ]]; then
    make_model libero-tiny "$out/libero-tiny.svm"
    make_model libero-8b "$out/libero-8b.svm"
    args+=(--decode "$out/libero-8b.svm" --policy "$out/libero-tiny.svm" --policy-layers "$out/libero-8b.svm" --data "$root/tests/data")
    # llama.cpp side by side: stories260K (256-id prompt, 128 decoded) and Emu3-8B widths with 2 layers
    # (the embedding and the 184,622-id head in full; 128-id prompt, 16 decoded).
    make_llamacpp_pair --from "$root/tests/data/stories260K/stories260K.gguf" stories260K-q8_0
    make_llamacpp_pair --emu3-8b-layers 2 emu3-8b-l2-q8_0
    args+=(--llamacpp "$out/stories260K-q8_0.svm,$out/stories260K-q8_0.gguf,256,128"
           --llamacpp "$out/emu3-8b-l2-q8_0.svm,$out/emu3-8b-l2-q8_0.gguf,128,16"
           --llamacpp-peer "$root/tools/bench/llamacpp_peer.mjs")
fi
exec "$build/bin/svla-bench" --json "$out/bench.json" "${args[@]}"
