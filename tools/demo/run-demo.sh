#!/usr/bin/env bash
# make demo — the closed loop for about 20 s on the simulated HAL: svla-run with 7 simulated CiA 402
# joint drives and the Franka Hand on a SimBus (the real CANopen master and FrankaCanArm above them),
# camera frames replayed from real BridgeData (tests/data/bridge_v1_octo_debug), and a policy:
#   --model FILE.svm   a real model image through the runtime Policy (make demo MODEL=FILE.svm)
#   (default)          a small synthetic StructVLA-architecture model made here by
#                      `svla-convert --synthetic` when this build has it; otherwise the replay backend,
#                      which plays the recorded BridgeData actions (no model in the loop).
# It prints svla-run's summary and where the trace and the plots are.
#
#   tools/demo/run-demo.sh [--model FILE.svm] [--seconds S] [--out DIR] [-- extra svla-run arguments]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
model=""
seconds=20
out="$root/build/demo"
extra=()
while [[ $# -gt 0 ]]; do
    case $1 in
        --model) model=$2; shift 2 ;;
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

backend_args=()
note=""
if [[ -n $model ]]; then
    [[ -f $model ]] || { echo "run-demo.sh: model image '$model' not found" >&2; exit 2; }
    backend_args=(--model "$model")
    note="policy: the model image $model through the runtime Policy."
elif [[ -x $convert ]] && "$run" --features | grep -q '^local-policy: yes' && "$convert" --help 2>&1 | grep -q -- '--synthetic'; then
    # The converter's synthetic policy presets (its usage lists them): the small Bridge one, as the
    # demo has one camera like the Bridge setting.
    usage=$("$convert" --help 2>&1 || true)
    preset=$(grep -o 'bridge-tiny' <<< "$usage" | head -1)
    [[ -z $preset ]] && preset=$(grep -oE '[a-z0-9]+-tiny' <<< "$usage" | head -1)
    model=$out/synthetic-structvla.svm
    if [[ -n $preset ]]; then
        echo "run-demo.sh: making a small synthetic StructVLA-architecture model: svla-convert --synthetic $preset -o $model"
        if SVLA_ROOT=$root "$convert" --synthetic "$preset" --data "$root/tests/data" -o "$model" >"$out/convert.log" 2>&1; then
            backend_args=(--model "$model")
            note="policy: a SYNTHETIC model ('$preset': random weights, the real StructVLA architecture, vocabulary layout and FAST tokenizer) through the real runtime Policy. ITS ACTIONS CARRY NO SKILL: the arm moves, but toward no task."
        else
            echo "run-demo.sh: svla-convert --synthetic failed (see $out/convert.log); falling back to the replay backend"
        fi
    fi
fi
if [[ ${#backend_args[@]} -eq 0 ]]; then
    backend_args=(--backend replay)
    note="policy: the replay backend — recorded BridgeData teleoperation actions (real WidowX data, 25 episodes), no model in the loop. They carry the demonstrator's skill on another robot, not a policy's."
fi

echo "run-demo.sh: $note"
echo "run-demo.sh: svla-run --config firmware/config/demo.yaml --seconds $seconds ${backend_args[*]} ${extra[*]:-}"
set +e
"$run" --config firmware/config/demo.yaml --seconds "$seconds" --trace "$out/trace.csv" --plots "$out/plots" \
    "${backend_args[@]}" "${extra[@]}"
rc=$?
set -e
echo
echo "run-demo.sh: $note"
echo "run-demo.sh: trace $out/trace.csv; plots $out/plots/joints.svg, end_effector.svg, tracking.svg"
echo "run-demo.sh: svla-run exited with $rc"
exit $rc
