#!/usr/bin/env python3
"""Builds the training-pickle layout StructVLA's extractors read (a list of dicts with a float64
`action` [T, D] array, an `image` path list and the name fields) from an svla episodes JSON file,
optionally normalised with q01/q99 exactly as tools/pickle_gen/pickle_generation_*.py do.
svla's own input adapter for producing the golden outputs; not part of StructVLA."""
import argparse, json, pickle
import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("--in", dest="inp", required=True)
ap.add_argument("--out", required=True)
ap.add_argument("--norm-stats", default=None)
ap.add_argument("--no-images", action="store_true")
a = ap.parse_args()
doc = json.load(open(a.inp))
eps = doc["episodes"] if isinstance(doc, dict) else doc
q01 = q99 = None
if a.norm_stats:
    ns = json.load(open(a.norm_stats))
    if "norm_stats" in ns:
        ns = next(iter(ns["norm_stats"].values()))
    q01 = np.asarray(ns["q01"], dtype=np.float64); q99 = np.asarray(ns["q99"], dtype=np.float64)
out = []
for ep in eps:
    act = np.asarray(ep["action"], dtype=np.float64)
    if q01 is not None and act.ndim == 2 and act.shape[0] > 0:
        act = np.clip(2 * (act - q01) / (q99 - q01 + 1e-8) - 1, -1, 1)
    d = {"action": act}
    if not a.no_images and "image_0_files" in ep:
        d["image"] = list(ep["image_0_files"])
    for k in ("episode_name", "task_name", "task", "name"):
        if k in ep: d[k] = ep[k]
    out.append(d)
pickle.dump(out, open(a.out, "wb"))
