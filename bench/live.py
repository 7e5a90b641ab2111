"""Live mode: latency and CPU share of a live session at 1 and 2 threads, beside the offline sampler's speed.

    python bench/live.py [--seconds 16] [--input file:PATH | NAME] [--full-pass-every 1,3]

Each thread count runs in a fresh process (torch's threads are set once per process): a live session on a
90 -> 150 BPM click track played in real time as a stand-in input (or the input named), the live defaults
(4 steps a window, 64-frame windows); then, in the same process, the offline sampler on a 10-second dance at the
request defaults. The CPU share is the process's CPU time over the session's wall time, per core. The machine is
shared: the load average is printed with the table.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import ROOT, load_average, table  # first: it puts the repository on sys.path

CHILD = r"""
import json, os, sys, time, numpy as np
sys.path.insert(0, {root!r})
from core.device import configure_threads
configure_threads({threads})
from core.pipeline import Pipeline
from core.live.inputs import open_input
from core.live.session import LiveOptions, LiveSession
pipe = Pipeline.from_checkpoint(device="cpu", threads={threads})
session = LiveSession(pipe, open_input({source!r}), {out!r}, LiveOptions(seconds={seconds}, full_pass_every={every}))
session.prepare()
c0, w0 = time.process_time(), time.perf_counter()
session.start()
result = session.run_headless()
cpu = (time.process_time() - c0) / (time.perf_counter() - w0)
s = result.stats
lat = np.asarray(s.latencies)
wt = np.asarray(session.window_times())
from core.paths import demo_song
music = pipe.music_condition(demo_song())
req = pipe.request(300, music=music)
pipe.sample(req)
t = []
for _ in range(3):
    t0 = time.perf_counter(); pipe.sample(req); t.append(time.perf_counter() - t0)
from core.plausibility import judge
verdict = judge(session.player.motion(), pipe.skeleton, pipe.fps).line()
print(json.dumps({{"p50": float(np.percentile(lat, 50)), "p95": float(np.percentile(lat, 95)),
                  "max": float(lat.max()), "overruns": s.overruns, "frames": s.frames, "cpu": cpu,
                  "window_p50": float(np.percentile(wt, 50)), "window_p95": float(np.percentile(wt, 95)),
                  "offline": [min(t), max(t)], "line": s.line(),
                  "person": verdict}}))
"""


def run(threads: int, source: str, seconds: float, out: str, every: int = 1) -> dict:
    code = CHILD.format(root=str(ROOT), threads=threads, source=source, seconds=seconds, out=out, every=every)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=16.0)
    ap.add_argument("--input", help="an input by name (default: a click track played in real time)")
    ap.add_argument("--full-pass-every", default="1", help="comma-separated LiveOptions.full_pass_every values")
    args = ap.parse_args()
    import os
    import platform
    tmp = Path(tempfile.mkdtemp(prefix="bench-live-"))
    source = args.input
    if source is None:
        sys.path.insert(0, str(ROOT / "tests" / "live"))
        from live_clicks import click_track
        half = args.seconds / 2
        source = "file:" + str(click_track(tmp / "clicks.wav", ((90, half), (150, half)), sr=16000))
    print(f"# Live mode benchmark\n\nmachine: {platform.machine()}, {os.cpu_count()} cores; command: "
          f"`python bench/live.py {' '.join(sys.argv[1:])}`; input {source}, {args.seconds:g} s\n\n"
          f"at the start: {load_average()}\n")
    rows = []
    for every in (int(v) for v in args.full_pass_every.split(",")):
        for threads in (1, 2):
            r = run(threads, source, args.seconds, str(tmp / f"take{threads}_{every}.mofusion"), every)
            rows.append([every, threads, f"{r['p50'] * 1e3:.0f}", f"{r['p95'] * 1e3:.0f}", f"{r['max'] * 1e3:.0f}",
                         r["overruns"], r["frames"], f"{r['window_p50'] * 1e3:.0f} / {r['window_p95'] * 1e3:.0f}",
                         f"{100 * r['cpu'] / os.cpu_count():.0f}%", f"{r['offline'][0]:.2f}-{r['offline'][1]:.2f}",
                         r["person"]])
    print(table(["full pass every", "threads", "latency p50 (ms)", "p95 (ms)", "max (ms)", "overruns", "frames",
                 "window p50 / p95 (ms)", "CPU share", "offline 10 s dance (s)", "the take a person's"], rows))
    print(f"\nat the end: {load_average()}")


if __name__ == "__main__":
    main()
