#!/usr/bin/env python3
"""make soak — svla-run under faults and time on the simulated HAL (issue 14, "proven under load and time").

The real svla-run binary runs firmware/config/soak.yaml (demo.yaml but for the chunk age limit: 7 simulated CiA 402
joint drives and the hand on a SimBus under the real CANopen master, BridgeData frames from a
directory) with the synthetic StructVLA-architecture policy (svla-convert --synthetic bridge-tiny),
and svla-run's --fault-schedule injects faults into it (firmware/fault_schedule.h). Two parts:

  latching  one short svla-run per fault that must latch: heartbeat loss, EMCY, stop input,
            undervoltage, bus-off must end in FAULT (exit 3), the e-stop in ESTOP (exit 4). Each run
            is the recovery of the one before: a restart (the documented way out of a latched state)
            must reach RUNNING again before its fault is injected.
  long      one svla-run for SOAK_MINUTES with the faults it must ride through, repeated on a cycle:
            policy late (its chunks arrive stale), policy dead (no reply), frames corrupt (cut short,
            refused by the JPEG check). Each must leave the executive in RUNNING/HOLD, never FAULT or
            ESTOP, and fresh chunks must reach the controller again after the fault is cleared
            (accepted, or refused for their content — IK at the box — not for their age). It starts right
            after the e-stop run, so its first RUNNING is the recovery from the e-stop.

RSS, open fds and threads of each svla-run are sampled from /proc every second. After the first
minute of the long run (warm-up) they must not grow; the safety filter must count no violation and
the arm refuse no command in any run. Writes build/soak/ (samples.csv, soak.svg, soak.txt, the
runs' logs and traces), prints the table, and ends with exactly
  soak: M min, F faults injected, R ended right, V violations, rss +K KiB, fds +N
Exit status 1 when a fault ended wrong, a violation occurred, or RSS/fds grew; 2 for a set-up error.
"""
import argparse
import os
import re
import signal
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CONFIG = os.path.join(ROOT, "firmware", "config", "soak.yaml")

# Latching faults: (kind, schedule arguments, expected final state, expected exit status).
LATCHING = [
    ("heartbeat_loss", "1 2 node=3", "FAULT", 3),
    ("emcy", "1 2 node=5 code=0x2310", "FAULT", 3),
    ("stop_input", "1 2 node=2", "FAULT", 3),
    ("undervoltage", "1 2 node=6", "FAULT", 3),
    ("bus_off", "1 2", "FAULT", 3),
    ("estop", "1 2", "ESTOP", 4),
]
LATCH_AT_S = 10.0       # after boot: homing and the first chunks are done by then
LATCH_RUN_S = 15.0
# The long run's cycle of faults it must ride through: (kind, duration s, least settle s). The settle
# actually used follows the policy step measured in the latching runs (settle_times below).
RIDE_THROUGH = [("policy_late", 3.0, 8.0), ("policy_dead", 3.0, 8.0), ("frames_corrupt", 3.0, 8.0)]
# The step bound used for the settle: the slowest step of the latching runs times this margin, for
# steps slower than any they saw (the load of a shared host changes within minutes).
STEP_MARGIN = 1.5
SETTLE_SLACK_S = 2.0    # the frame period, the worker's retry and the report's own cycle
LONG_FIRST_AT_S = 10.0
GAP_S = 1.0
WARMUP_S = 60.0

EVENT = re.compile(r"^\[\s*([0-9.]+) s\] (.*)$")
FAULT_EVENT = re.compile(r"^info: fault (\d+) (\w+): (injected|cleared|ended) (?:for [0-9.]+ s )?in (\w+)")
TRANSITION = re.compile(r"^(\w+) -> (\w+): ")


def write_schedule(path, rows):
    with open(path, "w") as f:
        f.write("# written by tools/soak/soak.py: AT_S KIND [DURATION_S [SETTLE_S]] [options]\n")
        for r in rows:
            f.write(r + "\n")


def proc_sample(pid):
    """(rss KiB, open fds, threads) of a live process, or None when it has gone."""
    try:
        rss = threads = None
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    rss = int(line.split()[1])
                elif line.startswith("Threads:"):
                    threads = int(line.split()[1])
        fds = len(os.listdir(f"/proc/{pid}/fd"))
        if rss is None or threads is None:
            return None
        return rss, fds, threads
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None


def run_svla(name, args, seconds, out_dir, samples, t_offset):
    """Runs svla-run, sampling it each second; returns (exit status, console lines)."""
    log_path = os.path.join(out_dir, f"{name}.log")
    with open(log_path, "w") as log:
        p = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        start = time.monotonic()
        next_sample = start + 1.0
        hard_limit = seconds + 60
        while p.poll() is None:
            now = time.monotonic()
            if now >= next_sample:
                s = proc_sample(p.pid)
                if s:
                    samples.append((name, t_offset + now - start, now - start) + s)
                next_sample += 1.0
            if now - start > hard_limit:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                break
            time.sleep(0.05)
        rc = p.wait()
    with open(log_path) as f:
        return rc, f.read().splitlines(), time.monotonic() - start


def parse_events(lines):
    """Console events: list of (t, text)."""
    out = []
    for line in lines:
        m = EVENT.match(line)
        if m:
            out.append((float(m.group(1)), m.group(2)))
    return out


def fault_records(events):
    """fault index -> {kind, injected_t, injected_in, cleared_t, ended_t, ended_in}."""
    faults = {}
    for t, text in events:
        m = FAULT_EVENT.match(text)
        if not m:
            continue
        f = faults.setdefault(int(m.group(1)), {"kind": m.group(2)})
        f[m.group(3) + "_t"] = t
        f[m.group(3) + "_in"] = m.group(4)
        if "; not injected: " in text or "; not cleared: " in text:
            f["error"] = text
    return faults


def transitions(events):
    out = []
    for t, text in events:
        m = TRANSITION.match(text)
        if m:
            out.append((t, m.group(1), m.group(2)))
    return out


def fresh_chunk_between(events, t0, t1):
    """A fresh chunk reached the controller and was judged in [t0, t1]: accepted (-> RUNNING, or a
    "chunk" event of --verbose), or refused for its content (IK, workspace) rather than for its age.
    The synthetic model has no skill: it often drives the TCP to the workspace box, where IK refuses
    its chunks and the arm holds; the policy path has still recovered."""
    for t, text in events:
        if not t0 <= t <= t1:
            continue
        if text.startswith("chunk: ") or re.match(r"^\w+ -> RUNNING: ", text):
            return True
        if text.startswith("chunk refused: ") and " old" not in text:
            return True
    return False


def policy_latency_max_s(lines):
    """The slowest policy step of a run (svla-run's summary), in seconds, or None."""
    for line in lines:
        m = re.search(r"^policy .*latency p50 [0-9.]+ ms, p99 [0-9.]+ ms, max ([0-9.]+) ms", line)
        if m:
            return float(m.group(1)) / 1000.0
    return None


def chunk_max_age_s():
    """soak.yaml's safety.chunk_max_age_ms, in seconds: policy_late makes each step that much + 0.5 s late."""
    with open(CONFIG) as f:
        m = re.search(r"^\s*chunk_max_age_ms:\s*([0-9.]+)", f.read(), re.M)
    return float(m.group(1)) / 1000.0 if m else 1.5


def settle_times(step_s, late_s):
    """kind -> settle (s) for a policy whose step takes up to step_s: how long after a fault is cleared
    the first fresh chunk can take to reach the controller, with sync stepping (one step at a time).
      policy_late     a late step begun just before the clear still runs (late_s + step_s) and its chunk
                      is stale; the step after it (step_s) gives the first fresh chunk
      policy_dead     a dead step fails at once, so none is in flight: the worker's next step (step_s)
      frames_corrupt  corrupt sets are refused before a step: the next whole set (a frame period,
                      in the slack) and its step (step_s)
    plus SETTLE_SLACK_S, and never below RIDE_THROUGH's settle (the schedule as designed for an
    unloaded host)."""
    need = {"policy_late": late_s + 2 * step_s, "policy_dead": step_s, "frames_corrupt": step_s}
    return {kind: max(least, round(need[kind] + SETTLE_SLACK_S, 1)) for kind, _, least in RIDE_THROUGH}


def summary_counts(lines):
    """(violations, refused by the arm) from the summary's safety line."""
    for line in lines:
        if line.startswith("safety "):
            v = re.search(r"(\d+) violations", line)
            r = re.search(r"(\d+) refused by the arm", line)
            if v and r:
                return int(v.group(1)), int(r.group(1))
    return None


def svg_plot(path, samples, marks):
    """RSS, fds and threads against time, one panel each, faults marked."""
    if not samples:
        return
    w, h, left, right, top, panel_h, gap = 960, 560, 70, 20, 30, 140, 40
    t_max = max(s[1] for s in samples) or 1.0
    panels = [("RSS [MiB]", lambda s: s[3] / 1024.0, "#1f77b4"), ("open fds", lambda s: s[4], "#2ca02c"),
              ("threads", lambda s: s[5], "#d62728")]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">',
           '<rect width="100%" height="100%" fill="white"/>',
           f'<text x="{left}" y="18" font-size="13">svla-run soak: RSS, open fds and threads per second '
           f'(runs one after another; dashed: faults injected)</text>']
    x_of = lambda t: left + (w - left - right) * t / t_max
    for i, (label, value, colour) in enumerate(panels):
        y0 = top + i * (panel_h + gap)
        vals = [value(s) for s in samples]
        lo, hi = min(vals), max(vals)
        if hi - lo < 1e-9:
            lo, hi = lo - 1, hi + 1
        pad = (hi - lo) * 0.1
        lo, hi = lo - pad, hi + pad
        y_of = lambda v: y0 + panel_h - panel_h * (v - lo) / (hi - lo)
        out.append(f'<rect x="{left}" y="{y0}" width="{w - left - right}" height="{panel_h}" fill="none" stroke="#888"/>')
        out.append(f'<text x="5" y="{y0 + 12}">{label}</text>')
        out.append(f'<text x="5" y="{y0 + panel_h}">{lo:.1f}</text><text x="5" y="{y0 + 26}">{hi:.1f}</text>')
        for t, kind in marks:
            out.append(f'<line x1="{x_of(t):.1f}" y1="{y0}" x2="{x_of(t):.1f}" y2="{y0 + panel_h}" stroke="#bbb" stroke-dasharray="3,3">'
                       f'<title>{kind}</title></line>')
        run = None
        pts = []
        for s, v in zip(samples, vals):
            if s[0] != run and pts:
                out.append(f'<polyline fill="none" stroke="{colour}" points="{" ".join(pts)}"/>')
                pts = []
            run = s[0]
            pts.append(f"{x_of(s[1]):.1f},{y_of(v):.1f}")
        if pts:
            out.append(f'<polyline fill="none" stroke="{colour}" points="{" ".join(pts)}"/>')
    y_axis = top + 3 * (panel_h + gap) - gap + 16
    out.append(f'<text x="{left}" y="{y_axis}">0 s</text><text x="{w - right - 40}" y="{y_axis}">{t_max:.0f} s</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=float(os.environ.get("SOAK_MINUTES", "60")))
    ap.add_argument("--build", default=os.environ.get("SVLA_BUILD", os.path.join(ROOT, "build")))
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    if a.minutes < 1:
        print("soak.py: --minutes must be >= 1 (growth is measured from the end of the first minute)", file=sys.stderr)
        return 2
    run = os.path.join(a.build, "bin", "svla-run")
    convert = os.path.join(a.build, "bin", "svla-convert")
    out = a.out or os.path.join(a.build, "soak")
    os.makedirs(out, exist_ok=True)
    for b in (run, convert):
        if not os.access(b, os.X_OK):
            print(f"soak.py: {b} not built (make bins)", file=sys.stderr)
            return 2
    model = os.path.join(out, "synthetic-structvla.svm")
    if not os.path.exists(model):
        r = subprocess.run([convert, "--synthetic", "bridge-tiny", "--data", os.path.join(ROOT, "tests", "data"), "-o", model],
                           cwd=ROOT, env=dict(os.environ, SVLA_ROOT=ROOT), capture_output=True, text=True)
        if r.returncode != 0:
            print(f"soak.py: svla-convert --synthetic failed:\n{r.stdout}{r.stderr}", file=sys.stderr)
            return 2

    def svla_args(name, seconds, schedule):
        return [run, "--config", CONFIG, "--seconds", f"{seconds:g}", "--model", model, "--trace", os.path.join(out, f"{name}.csv"),
                "--fault-schedule", schedule, "--verbose"]

    samples = []          # (run, t overall, t in run, rss KiB, fds, threads)
    marks = []            # (t overall, kind)
    rows = []             # table rows
    t_offset = 0.0
    violations = 0
    previous = None
    step_max_s = 0.0      # the slowest policy step of the latching runs
    load_start = os.getloadavg()

    # --- Latching faults, one run each; each run is also the recovery from the one before.
    for i, (kind, extra, want, want_rc) in enumerate(LATCHING):
        name = f"latch{i}-{kind}"
        sched = os.path.join(out, f"{name}.sched")
        write_schedule(sched, [f"{LATCH_AT_S:g} {kind} {extra}"])
        print(f"soak: {name}: svla-run {LATCH_RUN_S:g} s, {kind} at {LATCH_AT_S:g} s", flush=True)
        rc, lines, took = run_svla(name, svla_args(name, LATCH_RUN_S, sched), LATCH_RUN_S, out, samples, t_offset)
        events = parse_events(lines)
        trans = transitions(events)
        faults = fault_records(events)
        f = faults.get(0, {})
        counts = summary_counts(lines)
        step_max_s = max(step_max_s, policy_latency_max_s(lines) or 0.0)
        if counts:
            violations += counts[0] + counts[1]
        else:
            violations += 1  # no summary: the run did not end as svla-run ends
        if previous:
            ran = any(to == "RUNNING" for _, _, to in trans)
            rows.append((f"restart after {previous}", name, "RUNNING", "RUNNING" if ran else "never RUNNING", ran))
        if "injected_t" in f:
            marks.append((t_offset + f["injected_t"], kind))
        ended = f.get("ended_in", "not reported")
        ok = ended == want and rc == want_rc and f.get("injected_in") in ("READY", "RUNNING", "HOLD") and "error" not in f
        rows.append((kind, name, f"{want} (exit {want_rc})", f"{ended} (exit {rc}; injected in {f.get('injected_in', '-')})", ok))
        previous = kind
        t_offset += took + GAP_S
        time.sleep(GAP_S)

    # --- The long run: faults it must ride through, on a cycle.
    seconds = a.minutes * 60.0
    late_s = chunk_max_age_s() + 0.5
    step_bound_s = STEP_MARGIN * step_max_s
    settle_by_kind = settle_times(step_bound_s, late_s)
    print(f"soak: policy step max {step_max_s:.2f} s in the latching runs (load {os.getloadavg()[0]:.1f}); settle for a step of "
          f"{step_bound_s:.2f} s: " + ", ".join(f"{k} {v:g} s" for k, v in settle_by_kind.items()), flush=True)
    schedule = []
    at = LONG_FIRST_AT_S
    while True:
        cycle = []
        for kind, dur, _ in RIDE_THROUGH:
            cycle.append((at, kind, dur, settle_by_kind[kind]))
            at += dur + settle_by_kind[kind] + GAP_S
        if at + 2.0 > seconds:
            break
        schedule.extend(cycle)
    name = "long"
    sched = os.path.join(out, "long.sched")
    write_schedule(sched, [f"{t:g} {k} {d:g} {s:g}" for t, k, d, s in schedule])
    print(f"soak: long: svla-run {seconds:g} s, {len(schedule)} faults to ride through", flush=True)
    rc, lines, took = run_svla(name, svla_args(name, seconds, sched), seconds, out, samples, t_offset)
    events = parse_events(lines)
    trans = transitions(events)
    faults = fault_records(events)
    counts = summary_counts(lines)
    violations += (counts[0] + counts[1]) if counts else 1
    latched = [(t, to) for t, _, to in trans if to in ("FAULT", "ESTOP")]
    if previous:
        ran = any(to == "RUNNING" for _, _, to in trans)
        rows.append((f"restart after {previous}", name, "RUNNING", "RUNNING" if ran else "never RUNNING", ran))
    for idx, (t, kind, dur, settle) in enumerate(schedule):
        f = faults.get(idx, {})
        if "injected_t" in f:
            marks.append((t_offset + f["injected_t"], kind))
        ended = f.get("ended_in", "not reported")
        cleared = f.get("cleared_t")
        resumed = cleared is not None and fresh_chunk_between(events, cleared, f.get("ended_t", 1e18) + 0.5)
        ok = ended in ("RUNNING", "HOLD") and resumed and "error" not in f and not any(t <= lt <= t + dur + settle for lt, _ in latched)
        rows.append((kind, f"long @ {t:g} s", "RUNNING/HOLD, fresh chunks again", f"{ended}{', fresh chunks again' if resumed else ', no fresh chunk after'}", ok))
    long_ok = rc == 0 and not latched
    rows.append(("(whole long run)", name, "exit 0, never FAULT/ESTOP", f"exit {rc}" + (f", {latched[0][1]} at {latched[0][0]:.1f} s" if latched else ""), long_ok))

    # --- Resources of the long run: growth from the end of the first minute.
    long_samples = [s for s in samples if s[0] == "long"]
    after = [s for s in long_samples if s[2] >= WARMUP_S]
    rss_growth = fds_growth = threads_growth = 0
    if after:
        base = after[0]
        rss_growth = max(s[3] for s in after) - base[3]
        fds_growth = max(s[4] for s in after) - base[4]
        threads_growth = max(s[5] for s in after) - base[5]
    else:
        print("soak: note: the long run ended before its first minute; no growth measured", flush=True)

    with open(os.path.join(out, "samples.csv"), "w") as f:
        f.write("run,t_s,t_run_s,rss_kib,fds,threads\n")
        for s in samples:
            f.write(f"{s[0]},{s[1]:.2f},{s[2]:.2f},{s[3]},{s[4]},{s[5]}\n")
    svg_plot(os.path.join(out, "soak.svg"), samples, marks)

    injected = sum(1 for r in rows if not r[0].startswith(("restart", "(")))
    right = sum(1 for r in rows if r[4] and not r[0].startswith(("restart", "(")))
    all_ok = all(r[4] for r in rows)
    table = ["", f"{'fault':<28} {'run':<22} {'expected':<34} {'ended':<44} ok", "-" * 134]
    for kind, where, want, got, ok in rows:
        table.append(f"{kind:<28} {where:<22} {want:<34} {got:<44} {'yes' if ok else 'NO'}")
    table.append("-" * 134)
    if long_samples:
        rss = [s[3] for s in long_samples]
        table.append(f"long run: RSS {min(rss) / 1024:.1f}..{max(rss) / 1024:.1f} MiB, fds {min(s[4] for s in long_samples)}.."
                     f"{max(s[4] for s in long_samples)}, threads {min(s[5] for s in long_samples)}..{max(s[5] for s in long_samples)}; "
                     f"growth after {WARMUP_S:.0f} s: rss +{rss_growth} KiB, fds +{fds_growth}, threads +{threads_growth}")
    table.append(f"policy step max {step_max_s:.2f} s (latching runs), in the long run {policy_latency_max_s(lines) or 0:.2f} s "
                 f"(late steps included); settle " + ", ".join(f"{k} {v:g} s" for k, v in settle_by_kind.items()))
    table.append(f"load average {load_start[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    table.append(f"violations (safety filter) + commands refused by the arm, all runs: {violations}")
    table.append(f"samples {os.path.join(out, 'samples.csv')}, plot {os.path.join(out, 'soak.svg')}, logs {out}/*.log")
    last = (f"soak: {a.minutes:g} min, {injected} faults injected, {right} ended right, {violations} violations, "
            f"rss +{rss_growth} KiB, fds +{fds_growth}")
    with open(os.path.join(out, "soak.txt"), "w") as f:
        f.write("\n".join(table + [last]) + "\n")
    print("\n".join(table))
    print(last)
    failed = not all_ok or violations > 0 or rss_growth > 0 or fds_growth > 0 or threads_growth > 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
