"""Where a live frame's latency goes: buffering by design, a window's generation part by part, and queueing.

    python bench/live_breakdown.py [--seconds 30] [--input file:PATH] [--roots OLD,NEW] [--realtime 20]
                                   [--variant steps=4,window=48 ...]

A frame's latency (core.live.player) is when the view shows it less when its sound reached the input. The view
runs ``delay`` behind the input, ``delay`` the larger of the goal (LiveOptions.goal_s) and what the generator
needs: the 90th percentile of how late after its sound each window's first new frame was ready, plus a margin.
That first frame waits for a hop of sound (by design), for the generator to be free (queueing), then for the
window to be made (compute).

Part 1 (offline, no clock): the window loop of core.live.session on the input's audio fed a hop at a time, each
part timed as process CPU time and wall time (1 torch thread); each variant (a code root, and options) runs in
its own process, the variants alternating ``--repeat`` times. Part 2 (``--realtime`` s): a live session on the
input in real time per variant, alternating, with its latency and, per window, the wait for the generator
(queueing) and the compute. The load average is printed: the cores are shared. A benchmark: it asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from _common import ROOT, load_average, table

SIM = r"""
import json, math, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from core.device import configure_threads
configure_threads(1)
import core.diffusion.sampler as S
from core.constraints import Constraint
from core.editing.settings import GenerationSettings
from core.features.audio import SR, load_audio
from core.live.listen import LiveListener
from core.live.session import LiveOptions
from core.pipeline import MusicCondition, Pipeline
from core.plausibility import judge

T = {{}}
def timed(name, fn):
    def wrap(*a, **k):
        c, w = time.process_time(), time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            e = T.setdefault(name, [0.0, 0.0, 0])
            e[0] += time.process_time() - c; e[1] += time.perf_counter() - w; e[2] += 1
    return wrap

pipe = Pipeline.from_checkpoint(device="cpu", threads=1)
o = LiveOptions(**{options!r})
fps = pipe.fps
rs = GenerationSettings(text=o.style, length_s=8.0).replaced(steps=int(o.steps), seed=0).sampling
pipe.model.forward = timed("network passes", pipe.model.forward)
LiveListener.hear = timed("hear (tempo, spectra)", LiveListener.hear)
LiveListener._tempo = timed("  of which the tempo", LiveListener._tempo)
LiveListener.condition = staticmethod(timed("music condition (mel, chroma)", LiveListener.condition))
MusicCondition.rhythm_track = timed("rhythm track", MusicCondition.rhythm_track)
Pipeline.encode_text = timed("text encoding", Pipeline.encode_text)
Pipeline._tempo_lock = timed("tempo lock (time map, warp)", Pipeline._tempo_lock)
Pipeline.request = timed("request (all)", Pipeline.request)
S.on_character = timed("character (bones, floor)", S.on_character)
S.planted = timed("foot cleanup", S.planted)
Pipeline.sample = timed("sample (all)", Pipeline.sample)
y = load_audio({song!r}, sr=SR).samples[:int({seconds} * SR)]
L = LiveListener(pipe.style_of(o.style) if o.style else None)
motion, pos = [], 0
def feed(frame):
    global pos
    j = min(y.size, int(round(frame / fps * SR))); L.feed(y[pos:j]); pos = j
def window(done, end, w):
    h = L.hear()
    start = max(0, end - o.window, int(math.ceil(h.start * fps - 1e-9)))
    cond = L.condition(h)
    n = end - start + 1
    constraint, seam = None, 0
    if done > start:
        past = np.stack(motion[start:done])
        padded = np.concatenate([past, np.repeat(past[-1:], n - past.shape[0], axis=0)])
        constraint, seam = Constraint.seed_frames(padded, past.shape[0]), past.shape[0]
    req = pipe.request(n, music=cond, music_start=max(0.0, start / fps - h.start), text=o.style or None,
                       settings=rs, constraint=constraint, seam=seam, seed=w)
    res = pipe.sample(req)
    motion.extend(res.positions[0][done - start:end - start])
hop = max(1, int(round(o.hop_s * fps)))
feed(o.first); window(0, o.first, 0); done, w = o.first, 1
for _ in range(3):                                  # warm: the first windows are not timed
    feed(done + hop); window(done, done + hop, w); done += hop; w += 1
T.clear()
c0, w0, n = time.process_time(), time.perf_counter(), 0
last = int(y.size / SR * fps)
per = []
while done + hop <= last:
    feed(done + hop)
    c = time.process_time()
    window(done, done + hop, w); done += hop; w += 1; n += 1
    per.append(time.process_time() - c)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
j = judge(np.stack(motion), pipe.skeleton, fps)
print(json.dumps({{"windows": n, "cpu": cpu / n, "wall": wall / n, "cpu_p95": float(np.percentile(per, 95)),
                  "parts": {{k: [v[0] / n, v[1] / n, v[2] / n] for k, v in T.items()}},
                  "plausible": bool(j.plausible), "judge": j.line(), "hop": hop / fps,
                  "speed": float(np.linalg.norm(np.diff(np.stack(motion), axis=0), axis=-1).mean() * fps),
                  "fastest": float(j.joint_speed_mps)}}))
"""

LIVE = r"""
import json, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from core.device import configure_threads
configure_threads(1)
from core.live.inputs import open_input
from core.live.session import LiveOptions, LiveSession
from core.pipeline import Pipeline
from core.plausibility import judge
pipe = Pipeline.from_checkpoint(device="cpu", threads=1)
o = LiveOptions(seconds={seconds}, **{options!r})
session = LiveSession(pipe, open_input({source!r}), {out!r}, o)
session.prepare()
c0, w0 = time.process_time(), time.perf_counter()
session.start()
result = session.run_headless()
cpu = (time.process_time() - c0) / (time.perf_counter() - w0)
lat = np.asarray(result.stats.latencies)
hop = max(1, int(round(o.hop_s * pipe.fps)))
log = getattr(session, "window_log", [])
clock = session.clock
wait = [t0 - clock.arrival((d + min(hop, e - d)) / pipe.fps) for d, e, t0, t1 in log[3:]]
comp = [t1 - t0 for d, e, t0, t1 in log[3:]] or session.window_times()[3:]
ready = [t1 - clock.arrival(d / pipe.fps) for d, e, t0, t1 in log[3:]]
j = judge(session.player.motion(), pipe.skeleton, pipe.fps)
pc = lambda v, q: float(np.percentile(v, q)) if len(v) else float("nan")
print(json.dumps({{"p50": pc(lat, 50), "p95": pc(lat, 95), "overruns": result.stats.overruns,
                  "frames": result.stats.frames, "cpu": cpu, "wait": [pc(wait, 50), pc(wait, 95)],
                  "compute": [pc(comp, 50), pc(comp, 95)], "ready": [pc(ready, 50), pc(ready, 90)],
                  "delay": session.player.delay, "plausible": bool(j.plausible), "windows": len(comp)}}))
"""


CLI = r"""
import contextlib, io, json, sys, time
sys.path.insert(0, {root!r})
from core.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    rc = main(["live", "--input", {source!r}, "--seconds", "{seconds}", "--out", {out!r}])
import torch
print(json.dumps({{"rc": rc, "line": out.getvalue().strip().splitlines()[-1], "threads": torch.get_num_threads()}}))
"""


def child(code: str) -> dict:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    return json.loads(done.stdout.strip().splitlines()[-1])


def parse_variant(text: str) -> dict:
    out = {}
    for kv in filter(None, text.split(",")):
        k, v = kv.split("=")
        out[k] = type(getattr(__import__("core.live.session", fromlist=["LiveOptions"]).LiveOptions(), k))(v)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of the input simulated (part 1)")
    ap.add_argument("--input", default=None, help="file:PATH (default: a Sectoid song)")
    ap.add_argument("--roots", default=str(ROOT), help="code roots to compare, comma-separated (e.g. the main "
                                                       "checkout and this one)")
    ap.add_argument("--variant", action="append", default=None,
                    help="LiveOptions changes, e.g. steps=4,window=48 (repeatable; '' is the defaults)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--realtime", type=float, default=0.0, help="seconds of a real-time session per variant")
    ap.add_argument("--cli", type=float, default=0.0, help="seconds of `mofusion live` per code root (its defaults)")
    args = ap.parse_args(argv)
    song = args.input[len("file:"):] if args.input else \
        str(Path("/work/shared/data/music/sectoid/war_of_freedom/mix.ogg"))
    roots = args.roots.split(",")
    variants = []
    for v in args.variant or [""]:              # "@1:steps=4": on the second root only; else on every root
        if v.startswith("@"):
            i, v = v[1:].split(":", 1)
            variants.append((roots[int(i)], v))
        else:
            variants += [(root, v) for root in roots]
    names = [f"{Path(r).name}{' ' + v if v else ''}" for r, v in variants]
    print(f"# Live latency breakdown\n\ninput {song}, {args.seconds:g} s simulated; variants: {', '.join(names)}; "
          f"1 torch thread\n\nat the start: {load_average()}\n")
    sims: dict[str, list[dict]] = {n: [] for n in names}
    for _ in range(args.repeat):
        for n, (root, v) in zip(names, variants, strict=True):
            sims[n].append(child(SIM.format(root=root, options=parse_variant(v), song=song, seconds=args.seconds)))
    print(f"after part 1: {load_average()}\n")
    parts = list(dict.fromkeys(k for n in names for r in sims[n] for k in r["parts"]))
    rows = []
    for k in parts:
        row = [k]
        for n in names:
            c = min(r["parts"].get(k, [0, 0, 0])[0] for r in sims[n]) * 1e3
            w = min(r["parts"].get(k, [0, 0, 0])[1] for r in sims[n]) * 1e3
            calls = sims[n][0]["parts"].get(k, [0, 0, 0])[2]
            row.append(f"{c:.0f} / {w:.0f}" + (f" ({calls:g}x)" if k == "network passes" else ""))
        rows.append(row)
    rows.append(["**a window, all**"] + [f"{min(r['cpu'] for r in sims[n]) * 1e3:.0f} / "
                                         f"{min(r['wall'] for r in sims[n]) * 1e3:.0f}" for n in names])
    rows.append(["a window, CPU p95"] + [f"{min(r['cpu_p95'] for r in sims[n]) * 1e3:.0f}" for n in names])
    rows.append(["hop (buffering by design)"] + [f"{sims[n][0]['hop'] * 1e3:.0f}" for n in names])
    rows.append(["the take judged"] + [("plausible" if all(r["plausible"] for r in sims[n]) else "NOT plausible")
                                       for n in names])
    rows.append(["joint speed mean / p99 (m/s)"] + [f"{sims[n][0]['speed']:.2f} / {sims[n][0]['fastest']:.1f}"
                                                   for n in names])
    print("## A window's generation, ms a window: CPU / wall (best of the repeats)\n")
    print(table(["part"] + names, rows))
    for n in names:
        print(f"\n{n}: {sims[n][0]['judge']}")
    print("\nBy design beside it: an input block (20 ms) before a sound is heard, the player's margin (50 ms) over "
          "the 90th percentile of the windows' readiness, a frame's period (33 ms) and the view's tick (17 ms) "
          "before it is shown; the music features look no further than the sound heard (the last mel frames are "
          "zero-padded at now).")
    if args.realtime > 0:
        import tempfile
        tmp = Path(tempfile.mkdtemp(prefix="bench-breakdown-"))
        live: dict[str, list[dict]] = {n: [] for n in names}
        print(f"\n## Real time, {args.realtime:g} s a session, alternating\n\nat the start: {load_average()}\n")
        for i in range(args.repeat):
            for n, (root, v) in zip(names, variants, strict=True):
                live[n].append(child(LIVE.format(root=root, options=parse_variant(v), seconds=args.realtime,
                                                 source=f"file:{song}", out=str(tmp / f"t{i}.mofusion"))))
        rows = []
        for n in names:
            for r in live[n]:
                rows.append([n, f"{r['p50'] * 1e3:.0f}", f"{r['p95'] * 1e3:.0f}", r["overruns"],
                             f"{r['wait'][0] * 1e3:.0f} / {r['wait'][1] * 1e3:.0f}",
                             f"{r['compute'][0] * 1e3:.0f} / {r['compute'][1] * 1e3:.0f}",
                             f"{r['ready'][0] * 1e3:.0f} / {r['ready'][1] * 1e3:.0f}", f"{r['delay'] * 1e3:.0f}",
                             f"{100 * r['cpu']:.0f}%", "yes" if r["plausible"] else "NO"])
        print(table(["variant", "latency p50 (ms)", "p95 (ms)", "overruns", "queueing p50 / p95 (ms)",
                     "compute p50 / p95 (ms)", "first frame ready p50 / p90 (ms)", "final delay (ms)",
                     "CPU (of a core)", "plausible"], rows))
        print("\nqueueing: from a hop of sound having arrived to the window starting; first frame ready: from its "
              "sound arriving to its window done (the player's need is its 90th percentile + 50 ms)")
        print(f"\nat the end: {load_average()}")
    if args.cli > 0:
        import tempfile
        tmp = Path(tempfile.mkdtemp(prefix="bench-breakdown-cli-"))
        print(f"\n## `mofusion live --input file:SONG --seconds {args.cli:g}`, per code root, alternating\n\n"
              f"at the start: {load_average()}\n")
        rows = []
        for i in range(args.repeat):
            for root in roots:
                r = child(CLI.format(root=root, source=f"file:{song}", seconds=args.cli, out=str(tmp / f"c{i}.mofusion")))
                rows.append([Path(root).name, r["threads"], r["line"], load_average().split(" (")[0]])
        print(table(["code", "torch threads", "its last line", "after it"], rows))
        print(f"\nat the end: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
