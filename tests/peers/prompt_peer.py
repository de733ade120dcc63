"""An independent builder of StructVLA's policy prompt, checked against svla's.

Written from the documents, not from svla's code: the ids of docs/model-formats.md §1.3, the image block of
§1.4(b) (`boi "1*H*W" img <H·W visual ids, row-major> eof eoi`), and the eval wrapper's step() as
docs/model-formats.md §3.4 and StructVLA's reference/RoboVLMs/eval/libero/model_wrapper_emu.py describe it:
a vision queue of maxsize window_size holding each step's `video_process(mode="VLA_Video")` ids (the
image blocks of the views, then boa), an action queue of maxsize window_size − 1 holding each step's
generated ids including eoa, and the prompt `bos + instruction` followed by history[i] and, for
i < len(action_history), action_history[i]. The "1*H*W" text is tokenized as Qwen's pattern does:
every digit its own token ('0'..'9' = 15..24), '*' = 9.

Input: a JSON list of episodes, each
  {"name": str, "instruction_ids": [bos, ...] or "instruction_peer_ids": [...] (ids without bos),
   "window": L, "views": [[H, W], ...],
   "steps": [{"codes": [[view 0 codes], ...], "generated": [...], "prompt": [svla's ids]}, ...]}
Usage: prompt_peer.py EPISODES.json      (prints "N passed, N failed" last; one check per step)
"""
import json
import sys
from collections import deque

BOS, BOI, IMG, EOF, EOI, BOA, EOA = 151849, 151852, 151851, 151847, 151853, 151844, 151845
VISUAL_BASE, VISUAL_COUNT = 151854, 32768
QWEN_DIGIT_0, QWEN_STAR = 15, 9


def meta_text_ids(text):
    ids = []
    for ch in text:
        if ch.isdigit():
            ids.append(QWEN_DIGIT_0 + int(ch))
        elif ch == "*":
            ids.append(QWEN_STAR)
        else:
            raise ValueError(f"unexpected character {ch!r} in the image meta text")
    return ids


def image_block(codes, h, w):
    assert len(codes) == h * w, f"{len(codes)} codes for a {h}x{w} grid"
    assert all(0 <= c < VISUAL_COUNT for c in codes)
    return [BOI] + meta_text_ids(f"1*{h}*{w}") + [IMG] + [VISUAL_BASE + c for c in codes] + [EOF, EOI]


def check_episode(ep):
    """Yields (step index, ok, detail)."""
    if "instruction_ids" in ep:
        text = list(ep["instruction_ids"])
    else:
        text = [BOS] + list(ep["instruction_peer_ids"])
    window = ep["window"]
    vision_queue = deque(maxlen=window)
    action_queue = deque(maxlen=max(window - 1, 1))
    use_actions = window > 1
    for i, step in enumerate(ep["steps"]):
        obs = []
        for (h, w), codes in zip(ep["views"], step["codes"]):
            obs += image_block(codes, h, w)
        obs.append(BOA)
        vision_queue.append(obs)
        history, actions = list(vision_queue), list(action_queue) if use_actions else []
        want = list(text)
        for k, block in enumerate(history):
            want += block
            if k < len(actions):
                want += actions[k]
        got = step["prompt"]
        if got == want:
            yield i, True, f"{len(want)} ids, {len(history)} observations"
        else:
            at = next((k for k, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
            yield i, False, f"first difference at {at} (svla {got[at:at + 3]}, peer {want[at:at + 3]}); lengths {len(got)} / {len(want)}"
        gen = step["generated"]
        assert gen and gen[-1] == EOA, "generated ids must end with eoa"
        action_queue.append(list(gen))


def main():
    episodes = json.load(open(sys.argv[1]))
    passed = failed = 0
    for ep in episodes:
        results = list(check_episode(ep))
        bad = [r for r in results if not r[1]]
        passed += len(results) - len(bad)
        failed += len(bad)
        status = "PASS" if not bad else "FAIL"
        print(f"{status}  {ep['name']}: {len(results) - len(bad)}/{len(results)} steps agree")
        for i, _, detail in bad[:3]:
            print(f"    step {i}: {detail}")
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
