#!/usr/bin/env bash
# make demo — the closed loop for about 20 s on the simulated HAL: svla-run with 7 simulated CiA 402
# joint drives and the Franka Hand on a SimBus (the real CANopen master and FrankaCanArm above them),
# camera frames replayed from real BridgeData (tests/data/bridge_v1_octo_debug), and a policy:
#   (default)          svla's trained miniature StructVLA (tools/train/mini-bridge/, docs/mini-model.md):
#                      build/models/mini-bridge.svm, int8, converted here as `make mini-model` does when
#                      missing or older than the shipped checkpoint. When a stage-1 (planner) checkpoint
#                      is shipped beside it (tools/train/mini-bridge/planner-lm/, or --planner-hf DIR), it
#                      is converted with the VQ decoder into build/models/mini-bridge-planner.svm and the
#                      planner worker runs from it (docs/planner.md §3a): its foresight is saved and drawn.
#   --model FILE.svm   any model image through the runtime Policy (make demo MODEL=FILE.svm)
#   --synthetic        a small synthetic StructVLA-architecture model (random weights) made here
#   --replay           the replay backend: the recorded BridgeData actions, no model in the loop
# It prints svla-run's summary and where the trace and the plots are.
#
#   tools/demo/run-demo.sh [--model FILE.svm | --synthetic | --replay] [--planner-hf DIR | --planner-model FILE.svm | --no-planner]
#                          [--seconds S] [--out DIR] [-- extra svla-run arguments]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
model=""
mode=mini
planner_hf=""
planner_model=""
planner=auto
seconds=8
out="$root/build/demo"
extra=()
while [[ $# -gt 0 ]]; do
    case $1 in
        --model) model=$2; mode=model; shift 2 ;;
        --synthetic) mode=synthetic; shift ;;
        --replay) mode=replay; shift ;;
        --planner-hf) planner_hf=$2; planner=on; shift 2 ;;
        --planner-model) planner_model=$2; planner=on; shift 2 ;;
        --no-planner) planner=off; shift ;;
        --seconds) seconds=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --) shift; extra=("$@"); break ;;
        *) echo "run-demo.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
build=${SVLA_BUILD:-$root/build}
run=$build/bin/svla-run
convert=$build/bin/svla-convert
if [[ ! -x $run ]]; then
    echo "run-demo.sh: building svla (make) ..."
    make -C "$root" bins >/dev/null
fi
mkdir -p "$out"

ship=$root/tools/train/mini-bridge
models=$build/models
# The mini model's HF checkpoint folder `lm_dir` unpacked into `hf` (config + model.safetensors from
# its .gz), as `make mini-model` does; redone when the shipped file is newer.
unpack_checkpoint() {  # lm_dir hf
    local lm=$1 hf=$2
    if [[ ! -s $hf/model.safetensors || $lm/model.safetensors.gz -nt $hf/model.safetensors ]]; then
        mkdir -p "$hf"
        cp "$lm/config.json" "$hf/"
        [[ -f $lm/generation_config.json ]] && cp "$lm/generation_config.json" "$hf/"
        gzip -dc "$lm/model.safetensors.gz" > "$hf/model.safetensors.tmp" && mv "$hf/model.safetensors.tmp" "$hf/model.safetensors"
    fi
}
# svla-convert of the mini model as the Makefile's MINI_CONVERT (docs/mini-model.md), when `svm` is
# missing, older than its checkpoint or made from another folder.
convert_mini() {  # hf svm log extra-args...
    local hf=$1 svm=$2 log=$3
    shift 3
    local source
    source=$(cd "$hf" && pwd)
    if [[ ! -s $svm || $hf/model.safetensors -nt $svm || $(cat "$svm.source" 2>/dev/null) != "$source" ]]; then
        echo "run-demo.sh: converting $hf -> $svm"
        "$root/tools/train/convert-mini.sh" "$convert" "$hf" "$@" -o "$svm.tmp" > "$log" 2>&1 || { echo "run-demo.sh: svla-convert failed (see $log)" >&2; return 1; }
        mv "$svm.tmp" "$svm"
        echo "$source" > "$svm.source"  # which checkpoint it was made from (another one is converted anew)
    fi
}

# The foresight drawn: one row per plan (the last 6), the camera frame it foresaw from and each
# foreseen frame (planner.save_dir's context_<plan>.jpg, foresight_<plan>_<frame>.jpg, embedded as
# data URIs), with the plan's time from the trace's foresight events.
foresight_sheet() {  # dir trace svg
    local dir=$1 trace=$2 svg=$3 cell=160 gap=8 left=150 top=50
    local plans=() f p
    for f in "$dir"/context_*.jpg; do [[ -f $f ]] && plans+=("$(basename "$f" .jpg | sed 's/^context_//')"); done
    [[ ${#plans[@]} -gt 0 ]] || return 0
    [[ ${#plans[@]} -gt 6 ]] && plans=("${plans[@]: -6}")
    local frames=0
    for f in "$dir"/foresight_"${plans[0]}"_*.jpg; do [[ -f $f ]] && frames=$((frames + 1)); done
    local width=$((left + (frames + 1) * (cell + gap) + 20)); [[ $width -lt 760 ]] && width=760
    local height=$((top + ${#plans[@]} * (cell + 30) + 10))
    {
        echo "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" width=\"$width\" height=\"$height\" font-family=\"sans-serif\">"
        echo "<rect x=\"0\" y=\"0\" width=\"$width\" height=\"$height\" fill=\"white\"/>"
        echo "<text x=\"10\" y=\"22\" font-size=\"15\">What the planner foresaw: the camera frame it planned from, then each foreseen structured frame</text>"
        local row=0 y t
        for p in "${plans[@]}"; do
            y=$((top + row * (cell + 30)))
            t=$(awk -F, -v n="foresight $((10#$p)) frame 1/" '$2 == "foresight" && index($0, n) { print $1; exit }' "$trace")
            echo "<text x=\"10\" y=\"$((y + cell / 2))\" font-size=\"13\">plan $((10#$p))${t:+ at t = $t s}</text>"
            echo "<image x=\"$left\" y=\"$y\" width=\"$cell\" height=\"$cell\" preserveAspectRatio=\"none\" xlink:href=\"data:image/jpeg;base64,$(base64 -w0 "$dir/context_$p.jpg")\"/>"
            echo "<text x=\"$left\" y=\"$((y + cell + 14))\" font-size=\"11\">camera (now)</text>"
            for ((f = 1; f <= frames; f++)); do
                local x=$((left + f * (cell + gap)))
                [[ -f $dir/foresight_${p}_$f.jpg ]] || continue
                echo "<image x=\"$x\" y=\"$y\" width=\"$cell\" height=\"$cell\" preserveAspectRatio=\"none\" xlink:href=\"data:image/jpeg;base64,$(base64 -w0 "$dir/foresight_${p}_$f.jpg")\"/>"
                echo "<text x=\"$x\" y=\"$((y + cell + 14))\" font-size=\"11\">foreseen $f</text>"
            done
            row=$((row + 1))
        done
        echo "</svg>"
    } > "$svg"
}

backend_args=()
planner_args=()
note=""
case $mode in
    model)
        [[ -f $model ]] || { echo "run-demo.sh: model image '$model' not found" >&2; exit 2; }
        backend_args=(--model "$model")
        note="policy: the model image $model through the runtime Policy." ;;
    mini)
        mkdir -p "$models"
        unpack_checkpoint "$ship/lm" "$models/mini-bridge-hf"
        convert_mini "$models/mini-bridge-hf" "$models/mini-bridge.svm" "$out/convert.log" --quant int8 || exit 1
        # k = 1: the mini model was trained on windows of consecutive frames, one step apart, each with
        # the chunk from that step (docs/mini-model.md); executing one action per replayed frame keeps
        # the arm on the demonstration's time line (k = 5 would run five actions per recorded frame).
        backend_args=(--model "$models/mini-bridge.svm" --chunk-execute 1)
        note="policy: svla's trained miniature StructVLA (build/models/mini-bridge.svm, int8; docs/mini-model.md), trained on the 25 ten-step BridgeData episodes whose frames are replayed here. What 25 ten-step episodes teach is to reproduce those demonstrations from their own frames (which motion follows which frame of which of four tasks), not a general skill: it has never seen another scene, and the arm follows the demonstrations' motions only as far as the model remembers them (docs/mini-model.md, Skill)."
        if [[ $planner == auto && -d $ship/planner-lm ]]; then planner_hf=$ship/planner-lm; planner=on; fi ;;
    synthetic)
        model=$out/synthetic-structvla.svm
        echo "run-demo.sh: making a small synthetic StructVLA-architecture model: svla-convert --synthetic bridge-tiny -o $model"
        SVLA_ROOT=$root "$convert" --synthetic bridge-tiny --data "$root/tests/data" -o "$model" > "$out/convert.log" 2>&1 ||
            { echo "run-demo.sh: svla-convert --synthetic failed (see $out/convert.log)" >&2; exit 1; }
        backend_args=(--model "$model")
        note="policy: a SYNTHETIC model (bridge-tiny: random weights, the real StructVLA architecture, vocabulary layout and FAST tokenizer) through the real runtime Policy. ITS ACTIONS CARRY NO SKILL: the arm moves, but toward no task." ;;
    replay)
        backend_args=(--backend replay)
        note="policy: the replay backend — recorded BridgeData teleoperation actions (real WidowX data, 25 episodes), no model in the loop. They carry the demonstrator's skill on another robot, not a policy's." ;;
esac

# The planner (docs/planner.md §3a): a stage-1 checkpoint converted with the VQ decoder, or an image.
planner_note=""
if [[ $planner == on ]]; then
    if [[ -n $planner_hf ]]; then
        [[ -f $planner_hf/config.json ]] || { echo "run-demo.sh: --planner-hf $planner_hf: no config.json there" >&2; exit 2; }
        mkdir -p "$models"
        planner_dir=$planner_hf  # a folder with model.safetensors as it is, or the shipped layout (.gz)
        if [[ ! -f $planner_hf/model.safetensors ]]; then
            unpack_checkpoint "$planner_hf" "$models/mini-bridge-planner-hf"
            planner_dir=$models/mini-bridge-planner-hf
        fi
        convert_mini "$planner_dir" "$models/mini-bridge-planner.svm" "$out/convert-planner.log" --vq-decoder || exit 1
        planner_model=$models/mini-bridge-planner.svm
    fi
    [[ -f $planner_model ]] || { echo "run-demo.sh: planner image '$planner_model' not found" >&2; exit 2; }
    rm -rf "$out/foresight"
    planner_args=(--planner-model "$planner_model" --foresight-dir "$out/foresight")
    planner_note="planner: $planner_model foresees the next structured frame from the newest camera frame every few seconds (never in the control path); the foresight is in $out/foresight and drawn in $out/plots/foresight.svg."
elif [[ $mode == mini ]]; then
    planner_note="planner: off (no stage-1 checkpoint in tools/train/mini-bridge/planner-lm/: the policy checkpoint is stage 2, which no longer foresees frames; give one with --planner-hf DIR)."
fi

echo "run-demo.sh: $note"
[[ -n $planner_note ]] && echo "run-demo.sh: $planner_note"
echo "run-demo.sh: svla-run --config firmware/config/demo.yaml --seconds $seconds ${backend_args[*]} ${planner_args[*]:-} ${extra[*]:-}"
set +e
"$run" --config firmware/config/demo.yaml --seconds "$seconds" --trace "$out/trace.csv" --plots "$out/plots" \
    "${backend_args[@]}" "${planner_args[@]}" "${extra[@]}"
rc=$?
set -e
if [[ ${#planner_args[@]} -gt 0 ]]; then
    foresight_sheet "$out/foresight" "$out/trace.csv" "$out/plots/foresight.svg"
fi
# The mini model was shown one recorded episode, a frame per step: what it executed beside what the
# demonstrator did (tools/demo/follow_check.py; demo.yaml's camera path is the episode).
if [[ $mode == mini && -s $out/trace.csv ]]; then
    echo
    frames_dir=$(sed -nE 's/^ *path: *(.*frames\/[^ ]+).*/\1/p' "$root/firmware/config/demo.yaml" | head -1)
    /usr/bin/python3 "$root/tools/demo/follow_check.py" --trace "$out/trace.csv" \
        --episodes "$root/tests/data/bridge_v1_octo_debug/episodes.json" --frames "$root/firmware/config/$frames_dir" |
        tee "$out/follow.txt" || true
fi
echo
echo "run-demo.sh: $note"
[[ -n $planner_note ]] && echo "run-demo.sh: $planner_note"
echo "run-demo.sh: trace $out/trace.csv; plots $out/plots/joints.svg, end_effector.svg, tracking.svg$([[ -s $out/plots/foresight.svg ]] && echo ", foresight.svg")"
echo "run-demo.sh: svla-run exited with $rc"
exit $rc
