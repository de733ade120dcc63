#!/usr/bin/python3
"""svla's FAST codec (svla-fast) against independent implementations, for the three UniVLA tokenizers.

Peers: scipy.fft (DCT-II / inverse, orthonormal, float64) with numpy's round-half-even for the numbers,
and @huggingface/tokenizers (npm, tests/peers/fast_tokenizers_js.mjs) for the byte-level BPE. Python's
own UTF-8 decoder classifies invalid byte sequences.

Checks, per tokenizer:
  golden      the golden vectors (tests/data/fast_tokenizers/golden_vectors.json): code points, ids, error
  encode      N random smooth chunks: svla ids == tokenizers.js ids of scipy's code points
  decode      the same ids: svla coefficients == tokenizers.js decode; svla chunk == scipy idct (1e-12)
  malformed   M corrupted / random id sequences: svla succeeds exactly when the reference decode is
              in range with the right length (then with the same coefficients), else names the fault
              the reference implies
  relaxed     sequences of the wrong length: svla --relaxed == UniVLA's pad/truncate + scipy idct
Last line: "N passed, N failed".
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np
from scipy.fft import dct, idct

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tools", "train"))
from structvla_reference import byte_table  # noqa: E402  (the one ByteLevel table: tokenizers' bytes_char)
ROOT = os.path.dirname(os.path.dirname(HERE))
DATA = os.path.join(ROOT, "tests", "data", "fast_tokenizers")
TOKENIZERS = [("fast", 10), ("fast_bridge_t5_s50", 5), ("fast_calvin_norm_a10_s50", 10)]
DIM = 7
TOL = 1e-12
UTF8_FAULTS = {"stray-continuation-byte", "dangling-lead-byte", "malformed-utf8"}


def smooth_chunks(rng, n, horizon):
    """Random smooth chunks in [-1, 1]: a few sinusoids and a trend per dimension, a gripper step; some
    saturate at +-1 (clipping, as UniVLA's normalisation does) to reach the coefficient bounds."""
    t = np.arange(horizon)[:, None]
    out = []
    for i in range(n):
        amp = rng.uniform(0.05, 1.2, size=(1, DIM - 1))
        w = rng.uniform(0.05, 0.9, size=(1, DIM - 1))
        phase = rng.uniform(0, 2 * np.pi, size=(1, DIM - 1))
        x = amp * np.sin(w * t + phase) + rng.uniform(-0.6, 0.6, (1, DIM - 1))
        x += rng.uniform(-0.08, 0.08, (1, DIM - 1)) * t + 0.2 * amp * np.cos(2.3 * w * t + phase)
        if i % 10 == 0:
            x *= 3.0  # saturates: long runs at +-1
        x = np.clip(x, -1.0, 1.0)
        switch = rng.integers(0, horizon + 1)
        sign = rng.choice([-1.0, 1.0])
        grip = np.where(np.arange(horizon) < switch, sign, -sign)[:, None]
        if i % 7 == 0:
            grip = np.full((horizon, 1), sign)
        out.append(np.concatenate([x, grip], axis=1))
    out.append(np.ones((horizon, DIM)))
    out.append(-np.ones((horizon, DIM)))
    out.append(np.zeros((horizon, DIM)))
    return out


def reference_codepoints(chunk, scale, min_token):
    q = np.around(dct(chunk, axis=0, norm="ortho") * scale)
    return np.maximum(q.flatten() - min_token, 0).astype(int).tolist()


def run(cmd, lines):
    p = subprocess.run(cmd, input="\n".join(lines) + "\n", capture_output=True, text=True)
    out = [json.loads(l) for l in p.stdout.splitlines() if l.strip()]
    if len(out) != len(lines):
        sys.exit(f"{cmd[0]}: {len(out)} answers to {len(lines)} inputs; stderr: {p.stderr[-2000:]}")
    return out


def js(tokdir, requests):
    return run(["node", os.path.join(HERE, "fast_tokenizers_js.mjs"), tokdir], [json.dumps(r) for r in requests])


def svla_fast(bin_dir, args, values):
    return run([os.path.join(bin_dir, "svla-fast"), *args], [json.dumps(v) for v in values])


def utf8_fault(data):
    """The fault Python's strict decoder finds first, in svla's names, with its byte offset; None if valid."""
    try:
        data.decode("utf-8")
        return None
    except UnicodeDecodeError as e:
        b = data[e.start]
        if e.reason == "invalid start byte":
            return ("stray-continuation-byte" if 0x80 <= b <= 0xBF else "malformed-utf8"), e.start
        if e.reason == "unexpected end of data":
            return "dangling-lead-byte", e.start
        nxt = data[e.end] if e.end < len(data) else None
        # "invalid continuation byte": a non-continuation byte cut the sequence short (dangling), or a
        # continuation byte outside the lead byte's range (overlong, surrogate, > U+10FFFF: malformed).
        return ("malformed-utf8" if nxt is not None and 0x80 <= nxt <= 0xBF else "dangling-lead-byte"), e.start


class Report:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def check(self, name, good, total, detail=""):
        ok = good == total and total > 0
        self.passed += ok
        self.failed += not ok
        print(f"{'PASS' if ok else 'FAIL'} {name}: {good}/{total} agree{(' — ' + detail) if detail else ''}", flush=True)


def expected_decode(ids, vocab_size, horizon, scale, min_token, js_answer, raw_bytes, limit):
    """What svla must answer for an id sequence, derived from the reference decode."""
    if not ids:
        return {"empty"}, None
    if any(i >= vocab_size for i in ids):
        return {"unknown-id"}, None
    text = js_answer["text"]
    fault = utf8_fault(raw_bytes)
    for c in text:
        if c == 0xFFFD and fault is not None:
            return {fault[0]}, None
        if abs(c + min_token) > limit:
            return {"coefficient-out-of-range"}, None
    if fault is not None:  # a replacement character that is out of range too was caught above
        return {fault[0]}, None
    coeff = [c + min_token for c in text]
    want = horizon * DIM
    if len(coeff) < want:
        return {"too-few-coefficients"}, coeff
    if len(coeff) > want:
        return {"too-many-coefficients"}, coeff
    return {"ok"}, coeff


def univla_relaxed(coeff, horizon, scale):
    """UniVLA's UniversalActionProcessor.decode after ord(): truncate or zero-pad, reshape, idct."""
    want = horizon * DIM
    c = np.array(coeff[:want] + [0] * max(0, want - len(coeff)), dtype=float).reshape(horizon, DIM)
    return c.astype(int), idct(c / scale, axis=0, norm="ortho")


def check_tokenizer(rep, name, horizon, n_chunks, n_bad, bin_dir, rng):
    tokdir = os.path.join(DATA, name)
    cfg = json.load(open(os.path.join(tokdir, "processor_config.json")))
    scale, min_token, vocab_size = cfg["scale"], cfg["min_token"], cfg["vocab_size"]
    tj = json.load(open(os.path.join(tokdir, "tokenizer.json")))
    id_to_token = {i: s for s, i in tj["model"]["vocab"].items()}
    to_byte = byte_table()

    def token_bytes(i):
        s = id_to_token[i]
        if all(c in to_byte for c in s):
            return bytes(to_byte[c] for c in s)
        return s.encode("utf-8")  # raw-alphabet token: its own UTF-8 (Rust ByteLevel decoder)

    raw_ids = {i for i, s in id_to_token.items() if not all(c in to_byte for c in s)}
    limit = int(np.ceil(np.sqrt(horizon) * scale))

    # --- golden vectors
    g = json.load(open(os.path.join(DATA, "golden_vectors.json")))[name]
    gchunk = np.array(g["chunk"])
    g_ok = reference_codepoints(gchunk, scale, min_token) == g["codepoints"]
    g_ok &= js(tokdir, [{"encode": g["codepoints"]}])[0]["ids"] == g["ids"]
    g_ok &= svla_fast(bin_dir, ["encode", "--tokenizer", tokdir], [g["chunk"]])[0] == g["ids"]
    gdec = np.array(svla_fast(bin_dir, ["decode", "--tokenizer", tokdir, "--horizon", str(horizon), "--dim", "7"],
                              [g["ids"]])[0])
    err = float(np.abs(gdec - gchunk).max())
    g_ok &= abs(err - g["max_abs_err"]) < 1e-6
    rep.check(f"{name} golden", int(g_ok), 1, f"{len(g['ids'])} ids, round-trip error {err:.6f}")

    # --- encode: svla vs scipy + tokenizers.js
    chunks = smooth_chunks(rng, n_chunks, horizon)
    cps = [reference_codepoints(c, scale, min_token) for c in chunks]
    js_enc = js(tokdir, [{"encode": c} for c in cps])
    js_ids = [a["ids"] for a in js_enc]
    sv_ids = svla_fast(bin_dir, ["encode", "--tokenizer", tokdir], [c.tolist() for c in chunks])
    agree = sum(a == b for a, b in zip(js_ids, sv_ids))
    n_ids = sum(len(i) for i in js_ids)
    nel = sum(0x85 in c for c in cps)
    stock_wrong = sum(a["stock_ids"] != a["ids"] for a in js_enc)
    rep.check(f"{name} encode", agree, len(chunks),
              f"{n_ids} ids in all; {nel} chunks hold U+0085, on which stock tokenizers.js (JS \\s) "
              f"gives other ids for {stock_wrong}")

    # --- decode of those ids: coefficients vs tokenizers.js, chunk vs scipy idct
    dec_args = ["decode", "--tokenizer", tokdir, "--horizon", str(horizon), "--dim", "7"]
    js_dec = js(tokdir, [{"decode": i} for i in js_ids])
    sv_coef = svla_fast(bin_dir, dec_args + ["--coefficients"], js_ids)
    sv_chunk = svla_fast(bin_dir, dec_args, js_ids)
    agree, worst, roundtrip = 0, 0.0, 0.0
    for c, jd, coef, ch in zip(chunks, js_dec, sv_coef, sv_chunk):
        ref_coef = np.array([x + min_token for x in jd["text"]])
        if isinstance(coef, dict) or isinstance(ch, dict) or ref_coef.size != horizon * DIM:
            continue
        ref_chunk = idct(ref_coef.reshape(horizon, DIM) / scale, axis=0, norm="ortho")
        diff = float(np.abs(np.array(ch) - ref_chunk).max())
        worst = max(worst, diff)
        roundtrip = max(roundtrip, float(np.abs(np.array(ch) - c).max()))
        agree += (np.array(coef).flatten() == ref_coef).all() and diff <= TOL
    rep.check(f"{name} decode", agree, len(chunks),
              f"max |svla - scipy| {worst:.2e}, max round-trip error {roundtrip:.4f}")

    # --- malformed and random sequences
    seqs = []
    for k in range(n_bad):
        base = list(js_ids[k % len(js_ids)])
        kind = k % 6
        if kind == 0:    # one id replaced by a random id (raw-alphabet and lead-byte tokens included)
            base[rng.integers(len(base))] = int(rng.integers(vocab_size))
        elif kind == 1:  # last token dropped
            base = base[:-1]
        elif kind == 2:  # a random token appended
            base = base + [int(rng.integers(vocab_size))]
        elif kind == 3:  # fully random sequence
            base = [int(x) for x in rng.integers(0, vocab_size, size=rng.integers(1, 40))]
        elif kind == 4:  # a raw-alphabet token or a lone byte token spliced in
            pick = sorted(raw_ids) if raw_ids else [int(rng.integers(vocab_size))]
            base.insert(int(rng.integers(len(base) + 1)), int(pick[rng.integers(len(pick))]))
        else:            # an id at or past the vocab (UniVLA's off-by-one id is vocab_size)
            base[rng.integers(len(base))] = vocab_size + int(rng.integers(0, 3))
        seqs.append(base)
    seqs.append([])
    js_bad = js(tokdir, [{"decode": s} for s in seqs])
    sv_strict = svla_fast(bin_dir, dec_args + ["--coefficients"], seqs)
    sv_relaxed_coef = svla_fast(bin_dir, dec_args + ["--coefficients", "--relaxed"], seqs)
    sv_relaxed = svla_fast(bin_dir, dec_args + ["--relaxed"], seqs)
    agree, relaxed_agree, relaxed_total, stock_diff, stock_raw = 0, 0, 0, 0, 0
    faults = {}
    for s, jd, st, rc, rch in zip(seqs, js_bad, sv_strict, sv_relaxed_coef, sv_relaxed):
        raw = b"".join(token_bytes(i) for i in s if i < vocab_size)
        want, coeff = expected_decode(s, vocab_size, horizon, scale, min_token, jd, raw, limit)
        got = st["error"] if isinstance(st, dict) else "ok"
        faults[got] = faults.get(got, 0) + 1
        good = got in want
        if good and got == "ok":
            good = (np.array(st).flatten() == np.array(coeff)).all()
        agree += bool(good)
        if any(i in raw_ids for i in s) and jd["stock"] != jd["text"]:
            stock_raw += 1
        stock_diff += jd["stock"] != jd["text"]
        # relaxed: wrong length is no fault; everything else is the same as strict
        if want & {"too-few-coefficients", "too-many-coefficients", "ok"}:
            relaxed_total += 1
            ref_coef, ref_chunk = univla_relaxed(coeff, horizon, scale)
            if not isinstance(rc, dict) and not isinstance(rch, dict):
                relaxed_agree += bool((np.array(rc) == ref_coef).all() and
                                      np.abs(np.array(rch) - ref_chunk).max() <= TOL)
        else:
            relaxed_total += 1
            relaxed_agree += isinstance(rc, dict) and rc["error"] == got
    detail = ", ".join(f"{k} {v}" for k, v in sorted(faults.items()))
    rep.check(f"{name} malformed", agree, len(seqs), detail)
    rep.check(f"{name} relaxed", relaxed_agree, relaxed_total,
              f"stock tokenizers.js decodes {stock_diff} of these differently ({stock_raw} hold raw-alphabet tokens)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--chunks", type=int, default=1000)
    ap.add_argument("--malformed", type=int, default=600)
    a = ap.parse_args()
    bin_dir = os.path.join(a.build, "bin")
    rep = Report()
    for i, (name, horizon) in enumerate(TOKENIZERS):
        check_tokenizer(rep, name, horizon, a.chunks, a.malformed, bin_dir, np.random.default_rng(20250 + i))
    print(f"{rep.passed} passed, {rep.failed} failed")
    return 0 if rep.failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
