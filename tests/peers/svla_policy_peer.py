"""svla-policy end to end on synthetic StructVLA images, its prompts against the independent builder.

For the libero-tiny preset (agentview + wrist at 200×200, history 4, FAST+) and bridge-tiny (one
256×256 view, Bridge tokenizer): `svla-convert --synthetic`, then `svla-policy --dump-tokens
--grammar` over real BridgeData JPEGs with a --history folder long enough for the window to slide.
Checks, per step:
  - the instruction ids svla used are tiktoken's (npm, set up as Emu3Tokenizer: emu3_tiktoken.mjs)
    for the same text, after bos;
  - the prompt is what prompt_peer.py builds from those ids, the step's VQ codes and the earlier
    steps' generated ids (the wrapper's queues);
  - each step printed a K×7 chunk;
and that --no-kv-reuse (a full re-prefill every step) prints the same generated ids and actions.
Usage: svla_policy_peer.py BIN_DIR     (prints "N passed, N failed" last)
"""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, here)
from prompt_peer import check_episode  # noqa: E402
from peer_checks import report  # noqa: E402  (PASS/FAIL lines and the closing count)

root = os.path.abspath(os.path.join(here, "..", ".."))
FRAMES = os.path.join(root, "tests/data/bridge_v1_octo_debug/frames")


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return r.stdout


def tiktoken_ids(text):
    out = run(["node", os.path.join(here, "emu3_tiktoken.mjs"), text])
    return json.loads(out.splitlines()[0])


def episode_frames(name):
    return sorted(glob.glob(os.path.join(FRAMES, name, "*.jpg")))


def main():
    bin_dir = sys.argv[1]
    tool_prefix = os.environ.get("SVLA_TOOL_PREFIX", "").split()
    convert = tool_prefix + [os.path.join(bin_dir, "svla-convert")]
    policy = tool_prefix + [os.path.join(bin_dir, "svla-policy")]
    results = []
    cases = [
        # preset, views (front/wrist), horizon, instruction, frames for front and wrist
        ("libero-tiny", 2, 10, "put the carrot on the plate", "ep23_put_carrot_on_plate_7", "ep01_flip_pot_upright_which_is_in_sink_0"),
        ("bridge-tiny", 1, 5, "flip pot upright which is in sink", "ep01_flip_pot_upright_which_is_in_sink_0", None),
    ]
    with tempfile.TemporaryDirectory() as work:
        for preset, n_views, horizon, instruction, front_ep, wrist_ep in cases:
            try:
                image = os.path.join(work, preset + ".svm")
                run(convert + ["--synthetic", preset, "--data", os.path.join(root, "tests/data"), "-o", image])
                front, wrist = episode_frames(front_ep), episode_frames(wrist_ep) if wrist_ep else []
                hist = os.path.join(work, preset + "_history")
                steps_before = 6  # with the final step: 7 observations, so the 4-observation window slides 3 times
                if n_views == 2:
                    for view, files in (("front", front), ("wrist", wrist)):
                        os.makedirs(os.path.join(hist, view))
                        for f in files[:steps_before]:
                            shutil.copy(f, os.path.join(hist, view))
                else:
                    os.makedirs(hist)
                    for f in front[:steps_before]:
                        shutil.copy(f, hist)
                args = ["--model", image, "--instruction", instruction, "--front", front[steps_before],
                        "--history", hist, "--dump-tokens", "--grammar"]
                if n_views == 2:
                    args += ["--wrist", wrist[steps_before]]
                out = json.loads(run(policy + args))
                full = json.loads(run(policy + args + ["--no-kv-reuse"]))
            except Exception as e:
                results.append((preset, False, str(e)))
                continue
            peer_ids = tiktoken_ids(instruction)
            results.append((f"{preset} instruction ids", out["instruction_ids"] == [151849] + peer_ids,
                            f"svla {out['instruction_ids']}, tiktoken bos + {peer_ids}"))
            steps = out["steps"]
            shapes_ok = all(len(s["actions"]) == horizon and all(len(r) == 7 for r in s["actions"]) for s in steps)
            results.append((f"{preset} chunks", shapes_ok and len(steps) == steps_before + 1,
                            f"{len(steps)} steps of {horizon}x7 actions"))
            side = 25 if n_views == 2 else 32
            ep = {"name": preset, "instruction_peer_ids": peer_ids, "window": 4, "views": [[side, side]] * n_views, "steps": steps}
            for i, ok, detail in check_episode(ep):
                results.append((f"{preset} prompt step {i}", ok, detail))
            same = all(a["generated"] == b["generated"] and a["actions"] == b["actions"] and a["prompt"] == b["prompt"]
                       for a, b in zip(steps, full["steps"]))
            reused = sum(s["prompt_tokens"] - s["prefilled_tokens"] for s in steps)
            results.append((f"{preset} KV reuse = full prefill", same and len(full["steps"]) == len(steps),
                            f"same ids and actions; {reused} prompt ids came from the cache"))
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
