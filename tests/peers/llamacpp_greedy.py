#!/usr/bin/python3
"""Greedy ids of llama.cpp against svla's logits on the same ids (tests/peers/llamacpp_peer_test.sh).

  llamacpp_greedy.py expected IDS.json CASE PEER.json       llama.cpp's ids == the expected file's
  llamacpp_greedy.py agree PEER.json LOGITS.f32 VOCAB       svla's argmax at each position (logits of
      svla-generate --tokens … --mode decode) against llama.cpp's next id; prints
      "agree A/N first-divergence P" and exits 0 when every position agrees, 3 otherwise.
"""
import json
import sys

import numpy as np


def main():
    mode = sys.argv[1]
    if mode == "expected":
        want = json.load(open(sys.argv[2]))[sys.argv[3]]["tokens_including_bos"]
        got = json.load(open(sys.argv[4]))["ids"]
        if got != want:
            n = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
            print(f"llama.cpp ids differ from {sys.argv[3]} at position {n} (lengths {len(got)}, {len(want)})")
            return 3
        print(f"llama.cpp: {len(got)} ids as expected")
        return 0
    if mode == "agree":
        ids = json.load(open(sys.argv[2]))["ids"]
        vocab = int(sys.argv[4])
        logits = np.fromfile(sys.argv[3], np.float32).reshape(-1, vocab)
        if logits.shape[0] != len(ids):
            print(f"svla wrote {logits.shape[0]} logit rows for {len(ids)} ids")
            return 2
        svla_next = logits[:-1].argmax(axis=1)
        want = np.asarray(ids[1:])
        ok = svla_next == want
        first = int(np.argmin(ok)) + 1 if not ok.all() else -1
        print(f"agree {int(ok.sum())}/{len(want)} first-divergence {first}")
        return 0 if ok.all() else 3
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main())
