#!/usr/bin/env python3
"""Writes synthetic_episodes.json: long, already-normalised episodes built so that every keystep rule
of the three presets fires (several grasps and releases, slow and chattering grippers, flickers,
grasps at the last step, rest periods, spikes, episodes with one or no cue).

    /usr/bin/python3 tests/data/keysteps/make_synthetic.py tests/data/keysteps/synthetic_episodes.json

Deterministic (numpy seed 7). Values are rounded to 5 decimals, like a pickle of float64 actions.
"""
import json
import sys

import numpy as np

rng = np.random.default_rng(7)
OPEN, CLOSED = 1.0, -1.0


def direction(n, turn=0.15):
    """n unit vectors that wander smoothly."""
    v = rng.standard_normal(3)
    out = []
    for _ in range(n):
        v = v / (np.linalg.norm(v) + 1e-12) + turn * rng.standard_normal(3)
        out.append(v / (np.linalg.norm(v) + 1e-12))
    return np.array(out)


class Episode:
    def __init__(self, name, g0=OPEN):
        self.name = name
        self.pos, self.rot, self.grip = [], [], []
        self.g = g0

    def segment(self, n, speed, rot_speed=None, noise=0.01):
        rot_speed = speed if rot_speed is None else rot_speed
        if n <= 0:
            return self
        dp, dr = direction(n), direction(n)
        for i in range(n):
            self.pos.append(dp[i] * speed + noise * rng.standard_normal(3))
            self.rot.append(dr[i] * rot_speed + noise * rng.standard_normal(3))
            self.grip.append(self.g)
        return self

    def move(self, n, speed=0.45, noise=0.03):
        return self.segment(n, speed * (0.8 + 0.4 * rng.random()), noise=noise)

    def still(self, n, level=0.02):
        return self.segment(n, level, noise=level / 2)

    def set_gripper(self, g):
        self.g = g
        return self

    def ramp_gripper(self, target, n, speed=0.3):
        """Gripper moves linearly to target over n steps while the arm moves at `speed`."""
        start = self.g
        for i in range(1, n + 1):
            self.g = start + (target - start) * i / n
            self.segment(1, speed)
        self.g = target
        return self

    def chatter_gripper(self, base, n, amp=0.1, speed=0.02):
        """Gripper jitters by amp around base (same side of every threshold): it never settles."""
        for i in range(n):
            self.g = base + (amp if i % 2 else 0.0)
            self.segment(1, speed)
        self.g = base
        return self

    def alternate(self, n, slow=0.05, fast=0.6):
        """Speeds alternate slow/fast: ratio tests pass, window maxima fail -> no still keystep."""
        for i in range(n):
            self.segment(1, fast if i % 2 else slow, noise=0.003)
        return self

    def spike_window(self, quiet=0.02, spike=1.0):
        """Three quiet frames and a spike: ratio passes, the window maximum fails."""
        self.still(3, quiet)
        self.segment(1, spike, noise=0.0)
        return self

    def mean_fail_window(self, thr_guess=0.05):
        """Two frames just under the still threshold and two at 2.8x: ratio and max pass, mean fails."""
        for s in (0.9, 2.8, 0.9, 2.8):
            self.segment(1, s * thr_guess, noise=0.0)
        return self

    def to_json(self, index):
        a = np.concatenate([np.array(self.pos), np.array(self.rot), np.array(self.grip)[:, None]], axis=1)
        a = np.clip(a, -1.0, 1.0)
        a = np.round(a, 5)
        return {
            "episode_id": index,
            "episode_name": self.name,
            "language_instruction": "synthetic: " + self.name.replace("_", " "),
            "action": a.tolist(),
        }


eps = []
E = lambda name, g0=OPEN: eps.append(Episode(name, g0)) or eps[-1]

# Pick and place with clean grasps and releases, rest periods, quiet ending.
(E("pick_place_basic").still(10).move(25).still(5).set_gripper(CLOSED).still(3).move(30).still(6)
 .set_gripper(OPEN).still(4).move(25).still(14))
# Gripper ramps while the arm already moves: settle comes late, the onset is clamped to it.
(E("slow_grasp_ramp").still(8).move(20).ramp_gripper(CLOSED, 8, 0.5).move(30).still(10)
 .ramp_gripper(OPEN, 6, 0.4).move(20).still(10))
# Gripper chatters after the grasp: it never settles.
(E("chatter_no_settle").still(12).move(20).chatter_gripper(CLOSED, 30).move(25).still(12)
 .set_gripper(OPEN).chatter_gripper(OPEN - 0.2, 20).still(8))
# Close, reopen, close again within a few steps (flicker / regrip), twice.
(E("flicker_regrip").still(10).move(15).set_gripper(CLOSED).still(3).set_gripper(OPEN).still(3)
 .set_gripper(CLOSED).move(25).still(10).set_gripper(OPEN).still(2).set_gripper(CLOSED).still(2)
 .set_gripper(OPEN).move(20).still(12))
# Grasp at the very last step with tiny motion: the short flip is rejected.
E("grasp_last_step_small").still(20).move(20).still(15, 0.005)
eps[-1].grip[-1] = CLOSED
# Grasp at the last step with large motion: the short flip survives the magnitude check.
E("grasp_last_step_large").still(15).move(30).move(5, 0.9)
eps[-1].grip[-1] = CLOSED
# A flicker cluster ending at the last step (libero: forced change point, filter skipped).
E("flicker_at_end").still(15).move(30).still(10, 0.005)
eps[-1].grip[-5:-3] = [CLOSED, CLOSED]
eps[-1].grip[-1] = CLOSED
# After the grasp the arm stays still for longer than the lookahead: no onset.
(E("no_onset_after_grasp").still(10).move(25).set_gripper(CLOSED).still(25).move(30).still(10))
# Gripper in (-0.5, 0.5]: gt05 never changes, gt0 does.
(E("gripper_gt0", 0.3).still(10).move(20).set_gripper(-0.3).still(5).move(25).set_gripper(0.3).still(15))
# Gripper 0 / -0.4: only sign(g) >= 0 changes.
(E("gripper_sign", 0.0).still(10).move(20).set_gripper(-0.4).still(5).move(25).set_gripper(0.0).still(15))
# No cue at all: constant gripper, alternating speeds -> two backfills.
E("no_cue_backfill").alternate(60)
# Too short for a second backfill step.
E("short_no_cue").alternate(8)
# One still keystep early / late -> single backfill at the tail / the head.
E("single_still_early").alternate(7).still(6).alternate(50)
E("single_still_late").alternate(50).still(6).alternate(7)
# One grasp early and no other cue -> one flip in the first half, one backfill at the tail.
E("single_grasp_early").alternate(12).set_gripper(CLOSED).alternate(68)
# Spikes and mean failures among rest windows; libero relaxation far from flips.
(E("spikes_and_means").still(25).spike_window().still(6).mean_fail_window().still(10).move(20)
 .spike_window().mean_fail_window().still(30).move(15).still(40))
# Long episode without any grasp: libero relaxes everywhere.
(E("long_no_grasp").still(30).move(40).still(20).move(30, 0.3).still(25).move(50).still(30))
# Gripper chatter across the threshold: many change points (libero --skip_bad_cp_episode).
ep = E("many_change_points").still(10).move(10)
for i in range(26):
    ep.set_gripper(CLOSED if i % 2 == 0 else OPEN).still(3, 0.03)
ep.move(20).still(10)
# Very short episodes.
E("one_step").still(1)
E("two_steps").still(1).set_gripper(CLOSED).still(1)

# Random multi-grasp episodes: 2-4 grasp/release cycles, lengths about 80-400.
for k in range(22):
    ep = E(f"random_{k:02d}", OPEN if rng.random() < 0.8 else CLOSED)
    ep.still(int(rng.integers(3, 25)), float(rng.uniform(0.005, 0.04)))
    for c in range(int(rng.integers(2, 5))):
        ep.move(int(rng.integers(10, 50)), float(rng.uniform(0.2, 0.7)), float(rng.uniform(0.01, 0.08)))
        ep.still(int(rng.integers(0, 15)), float(rng.uniform(0.005, 0.05)))
        target = CLOSED if ep.g > 0 else OPEN
        kind = rng.random()
        if kind < 0.6:
            ep.set_gripper(target)
        elif kind < 0.8:
            ep.ramp_gripper(target, int(rng.integers(2, 10)), float(rng.uniform(0.0, 0.5)))
        else:
            ep.set_gripper(target).still(int(rng.integers(1, 4))).set_gripper(-target).still(1).set_gripper(target)
        ep.still(int(rng.integers(0, 20)), float(rng.uniform(0.005, 0.05)))
        if rng.random() < 0.3:
            ep.spike_window(spike=float(rng.uniform(0.5, 1.0)))
        if rng.random() < 0.3:
            ep.mean_fail_window(float(rng.uniform(0.02, 0.08)))
    ep.move(int(rng.integers(5, 40)), float(rng.uniform(0.2, 0.7)))
    ep.still(int(rng.integers(0, 30)), float(rng.uniform(0.005, 0.04)))

doc = {"fields": {"action": "normalised [dx,dy,dz,droll,dpitch,dyaw,gripper] in [-1, 1]; gripper 1 = open"},
       "episodes": [e.to_json(i) for i, e in enumerate(eps)]}
with open(sys.argv[1], "w") as f:
    json.dump(doc, f, separators=(",", ":"))
    f.write("\n")
print(len(eps), "episodes,", sum(len(e.grip) for e in eps), "steps")
