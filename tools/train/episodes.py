"""The 25 Bridge episodes of tests/data/bridge_v1_octo_debug, and one of them replayed through svla-policy
as the parity and speculative-decoding replays do. Standard library only, so that tools needing no torch
(speculative_replay.py) share it with common.py (which adds numpy actions)."""
import glob
import json
import os
import shutil
import subprocess

from paths import BRIDGE, FRAMES


def episodes():
    """The episodes in record order: dicts with record, instruction, action (10 lists of 7), frame paths, name."""
    meta = json.load(open(os.path.join(BRIDGE, "episodes.json")))["episodes"]
    out = []
    for ep in meta:
        files = [os.path.join(BRIDGE, f) if not os.path.isabs(f) else f for f in ep["image_0_files"]]
        if not all(os.path.exists(f) for f in files):
            files = sorted(glob.glob(os.path.join(FRAMES, f"ep{ep['record_index']:02d}_*", "image_0_t*.jpg")))
        out.append({"record": ep["record_index"], "instruction": ep["language_instruction"], "action": ep["action"],
                    "frames": files, "name": os.path.basename(os.path.dirname(files[0]))})
    return out


def svla_policy_episode(bin_dir, model, ep, work, args=()):
    """svla-policy over a whole episode: --history its frames but the last (copied into work/history),
    --front the last, one thread, plus args. Its JSON output, or {"error": its stderr}."""
    hist = os.path.join(work, "history")
    shutil.rmtree(hist, ignore_errors=True)
    os.makedirs(hist)
    for f in ep["frames"][:-1]:
        shutil.copy(f, hist)
    cmd = [os.path.join(bin_dir, "svla-policy"), "--model", model, "--instruction", ep["instruction"], "--front", ep["frames"][-1],
           "--history", hist, "--threads", "1", *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if not r.stdout.strip().startswith("{"):
        return {"error": r.stderr.strip()}
    return json.loads(r.stdout)
