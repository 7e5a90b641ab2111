"""Sampler speed and memory on this machine (issue: engine benchmarks). Prints Markdown tables.

    python bench/sampler.py [--checkpoint DIR] [--threads N] [--precision fp32|bf16] [--repeat 5] [--quick]

- ms per denoising step at 100, 300, 1000 and 5400 frames, with and without guidance;
- time to a 10-second (300-frame) result with DDPM-1000, DDIM-50, UniPC-10 and DPM-Solver++ at 20 and 10 steps,
  the ratio of each to DDPM-1000, and the time to the first preview (the first step's M0_hat in world positions);
- a whole 3-minute song (windowed) and the peak memory (RSS) of generating a 5-minute song, in fresh processes;
- the requests users make (``bench/_requests.py``): 10 s of the demo song and of a song far from the reference
  tempo at the defaults (tempo lock), with a prompt and with a named style, and the no-lock request as a reference,
  ``Pipeline.request`` and ``Pipeline.sample`` timed together;
- with ``--compare-precision``: the same requests with the network in float32 and in bf16 (time, distance between
  the results, BAS, bone-length std and foot skating of each).
Every figure is the range (min-max) over ``--repeat`` runs after a warm-up: the machine is shared, so one run
says little; the load average before and after is printed with the tables, and every table has a baseline timed
in the same run: ``bench/peers.py``'s MDM-sized denoiser (random weights, its published size), its step, its 50
guided steps, taking turns with our requests in the requests' table. Timing depends only on the
architecture, so any checkpoint of the demo model's config gives the same figures.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from functools import partial

import numpy as np
from _common import load_average, machine, table, timeit  # first: it puts the repository on sys.path

# isort: split

import torch  # noqa: E402
from _requests import describe, ratio_range, round_robin, user_requests  # noqa: E402
from peers import MdmDenoiser, mdm_sample  # noqa: E402

from core import names as N  # noqa: E402
from core.device import configure_threads  # noqa: E402
from core.diffusion.guidance import plan_guidance  # noqa: E402
from core.names import DDIM, DDPM, DPMPP, UNIPC  # noqa: E402
from core.pipeline import Pipeline  # noqa: E402

PROMPT = "a person dances energetically"


def _mel(n_frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((int(np.ceil(n_frames * 31.25 / 30)) + 1, 80)) * 15 - 40).astype(np.float32)


def _range(values, scale: float = 1.0, fmt: str = "{:.0f}") -> str:
    lo, hi = fmt.format(min(values) * scale), fmt.format(max(values) * scale)
    return lo if lo == hi else f"{lo}-{hi}"


def step_times(pipe, lengths, repeat):
    rows = []
    model, dev = pipe.model, pipe.device
    text = pipe.encode_text(PROMPT) if pipe.has_text else None
    bf16 = pipe.precision == "bf16"
    for n in lengths:
        x = torch.randn(1, model.cfg.n_features, n, device=dev)
        t = torch.tensor([500], device=dev)
        mel = torch.from_numpy(_mel(n))[None].to(dev) if pipe.has_music else None
        kw = {}
        if text is not None:
            kw = {"text": torch.from_numpy(text[0])[None].to(dev), "text_mask": torch.from_numpy(text[1])[None].to(dev)}
        # as in sampling: one cache per run, so the context and its keys/values are projected once
        g = 1 + pipe.has_music + pipe.has_text      # guidance rows: unconditional, music, text
        xb, tb = x.repeat(g, 1, 1), t.repeat(g)
        mb = mel.repeat(g, 1, 1) if mel is not None else None
        kb = {k: v.repeat(g, *([1] * (v.dim() - 1))) for k, v in kw.items()}
        reps = repeat if n <= 1000 else max(1, repeat // 2)
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            plain_cache, guided_cache = {}, {}
            plain = timeit(partial(model, x, t, music=mel, cache=plain_cache, **kw), reps)
            plain_cache.clear()       # a run's cache holds the attention masks: gigabytes at 5400 frames
            guided = timeit(partial(model, xb, tb, music=mb, cache=guided_cache, **kb), reps)
            guided_cache.clear()
        rows.append([n, f"{n / 30:.1f}", _range(plain, 1e3), _range(guided, 1e3)])
    # the baseline: the MDM-sized denoiser's step on its 10 s (200 frames at 20 fps), one pass and its two
    mdm, x, t = MdmDenoiser().eval(), torch.randn(1, 200, 263), torch.tensor([25])
    text = torch.randn(1, 512)
    with torch.inference_mode():
        one = timeit(partial(mdm, x, t, text, unconditional=False), repeat)
        two = timeit(lambda: (mdm(x, t, text, unconditional=False), mdm(x, t, text, unconditional=True)), repeat)
    rows.append(["200: MDM-sized peer (the baseline)", "10.0 at 20 fps", _range(one, 1e3),
                 _range(two, 1e3) + " (its two passes)"])
    return rows


def time_to_result(pipe, configs, repeat, prompt: bool = True):
    rows = []
    text = PROMPT if pipe.has_text and prompt else None
    totals = {}
    for sampler, steps in configs:
        req = pipe.request(300, text=text, sampler=sampler, steps=steps, plant_feet=False)   # the sampler alone
        req.music = _mel(300) if pipe.has_music else None
        first = []

        def run(req=req, first=first):      # this configuration's (timeit calls it at once)
            t0 = time.perf_counter()
            gen = pipe.stream(req)
            step = next(gen)
            _ = step.preview                # the first preview as the app shows it: positions in the world
            first.append(time.perf_counter() - t0)
            for _ in gen:
                pass
        few = steps <= 50
        times = timeit(run, repeat if few else 1, warmup=1 if few else 0)
        if few:
            first[:] = first[1:]            # drop the warm-up's
        totals[(sampler, steps)] = times
        rows.append([f"{sampler}-{steps}", steps, _range(times, 1, "{:.2f}"), None, _range(first, 1e3)])
    base = totals.get((DDPM, 1000))
    for r, key in zip(rows, totals, strict=True):
        r[3] = "-" if base is None or key == (DDPM, 1000) else \
            f"{np.median(base) / np.median(totals[key]):.0f}x faster"
    rows.append(["MDM-sized peer: ddpm-50, two passes", 50, _range(mdm_baseline(repeat), 1, "{:.2f}"), "-", "-"])
    return rows


def mdm_baseline(repeat: int) -> list[float]:
    """The baseline: the MDM-sized denoiser's 50 guided steps (``bench/peers.py``), after a warm-up."""
    mdm = MdmDenoiser().eval()
    with torch.inference_mode():
        return timeit(partial(mdm_sample, mdm), repeat)


def user_request_times(pipe, repeat: int):
    """The requests users make, taking turns with the MDM-sized denoiser's 50 guided steps in each round."""
    requests, notes = user_requests(pipe)
    mdm = MdmDenoiser().eval()
    jobs = {"MDM": partial(mdm_sample, mdm)}
    jobs.update({i: partial(u.run, pipe) for i, u in enumerate(requests)})
    with torch.inference_mode():
        times = round_robin(jobs, repeat)
    rows = [["MDM-sized peer (the baseline)", "-", 200, 2, _range(times["MDM"], 1, "{:.2f}"), "1x"]]
    for i, u in enumerate(requests):
        frames, n_rows = describe(pipe, u)
        rows.append([u.what, u.song, frames, n_rows, _range(times[i], 1, "{:.2f}"),
                     ratio_range(times["MDM"], times[i], paired=True)])
    return rows, notes


CHILD = r"""
import json, os, resource, sys, time, numpy as np
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from core.device import configure_threads
configure_threads({threads})
from core.pipeline import Pipeline
pipe = Pipeline.from_checkpoint({ckpt!r}, device="cpu", precision={precision!r})
n = int({seconds} * pipe.fps)
rng = np.random.default_rng(0)
req = pipe.request(n, steps={steps}, plant_feet=False, text={prompt!r} if pipe.has_text else None)
req.music = (rng.standard_normal((int(np.ceil(n * 31.25 / 30)) + 1, 80)) * 15 - 40).astype(np.float32) if pipe.has_music else None
t0 = time.perf_counter()
res = pipe.sample(req)
dt = time.perf_counter() - t0
# VmHWM, not ru_maxrss: Linux carries ru_maxrss across fork and exec, so it would report the parent's peak
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")]
peak = int(hwm[0].split()[1]) / 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"seconds": dt, "frames": int(res.positions.shape[1]), "peak_rss_mb": peak}}))
"""


MDM_CHILD = r"""
import json, sys, time, torch
sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r})
from core.device import configure_threads
configure_threads({threads})
from peers import MdmDenoiser, mdm_sample
mdm = MdmDenoiser().eval()
with torch.inference_mode():
    t0 = time.perf_counter()
    mdm_sample(mdm)
    dt = time.perf_counter() - t0
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")]
print(json.dumps({{"seconds": dt, "frames": 200, "peak_rss_mb": int(hwm[0].split()[1]) / 1024 if hwm else 0}}))
"""


def mdm_fresh(threads):
    """The baseline in a fresh process, as the whole songs: the MDM-sized denoiser's 50 guided steps, cold."""
    from pathlib import Path
    code = MDM_CHILD.format(root=str(Path(__file__).resolve().parent.parent), bench=str(Path(__file__).parent),
                            threads=threads)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def whole_song(ckpt, seconds, steps, threads, precision):
    from pathlib import Path
    root = str(Path(__file__).resolve().parent.parent)
    code = CHILD.format(root=root, bench=str(Path(__file__).parent), ckpt=str(ckpt), seconds=seconds,
                        steps=steps, threads=threads, precision=precision, prompt=PROMPT)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=3600)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def precision_comparison(ckpt, threads, seeds: int, repeat: int):
    """The same requests (the demo song, 10 s, dpmpp at the default steps, guidance on music and text) in float32 and bf16:
    time, how far apart the results are, and quality figures of each."""
    from core.metrics.beat_alignment import bas_bailando, bas_fact
    from core.metrics.physical import bone_length_consistency, foot_skating_ratio
    from core.paths import demo_song
    pipes = {p: Pipeline.from_checkpoint(ckpt, device="cpu", precision=p) for p in ("fp32", "bf16")}
    music = pipes["fp32"].music_condition(demo_song())
    beats = music.beats[music.beats < 10.0]
    out, times = {}, {}
    for p, pipe in pipes.items():
        reqs = [pipe.request(300, music=music, text=PROMPT if pipe.has_text else None, seed=k) for k in range(seeds)]
        out[p] = [pipe.sample(r).positions[0] for r in reqs]
        times[p] = timeit(partial(pipe.sample, reqs[0]), repeat)
    skel = pipes["fp32"].skeleton
    diff = [np.linalg.norm(a - b, axis=-1) for a, b in zip(out["fp32"], out["bf16"], strict=True)]
    rows = []
    for p in ("fp32", "bf16"):
        m = out[p]
        rows.append([p, _range(times[p], 1, "{:.2f}"),
                     f"{np.mean([bas_fact(x, beats, 30.0) for x in m]):.3f}",
                     f"{np.mean([bas_bailando(x, beats, 30.0) for x in m]):.3f}",
                     f"{100 * np.mean([bone_length_consistency(x, skel)['mean'] for x in m]):.2f}",
                     f"{np.mean([foot_skating_ratio(x, skel, 30.0) for x in m]):.3f}",
                     "-" if p == "fp32" else f"{100 * np.mean(diff):.1f} / {100 * np.max(diff):.1f}"])
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None, help="default: the bundled demo model")
    ap.add_argument("--threads", type=int, default=None, help="default: the cores not already busy")
    ap.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--songs", type=int, default=None, help="runs of each whole song (default 2, quick 1)")
    ap.add_argument("--quick", action="store_true", help="3 repeats, no DDPM-1000, no 5-minute song")
    ap.add_argument("--compare-precision", action="store_true", help="also float32 against bf16, same seeds")
    args = ap.parse_args()
    threads = configure_threads(args.threads)
    pipe = Pipeline.from_checkpoint(args.checkpoint, device="cpu", precision=args.precision)
    repeat = min(args.repeat, 3) if args.quick else args.repeat
    print(f"# Sampler benchmark\n\nmachine: {machine()}; model: {pipe.model.n_parameters() / 1e6:.2f} M parameters "
          f"({pipe.path}); music {'on' if pipe.has_music else 'off'}, text {'on' if pipe.has_text else 'off'}; "
          f"network precision {pipe.precision}\n\ncommand: `python bench/sampler.py {' '.join(sys.argv[1:])}`; "
          f"figures are min-max over {repeat} runs after a warm-up\n\nat the start: {load_average()}\n")
    print("## ms per denoising step (one candidate; guidance: unconditional, music and text rows in one batch)\n")
    print(table(["frames", "seconds", "no guidance (ms)", "guidance, one batched pass (ms)"],
                step_times(pipe, [100, 300, 1000, 5400], repeat)))
    print(f"\n{load_average()}")
    configs = [(DPMPP, 10), (DPMPP, N.DEFAULT_STEPS), (DPMPP, 20), (UNIPC, 10), (DDIM, 50)]
    configs = list(dict.fromkeys(configs))
    if not args.quick:
        configs = [(DDPM, 1000)] + configs
    guidance = (f"guidance {N.DEFAULT_GUIDANCE_MUSIC:g} on the music, {N.DEFAULT_GUIDANCE_TEXT:g} on a prompt "
                "(the defaults)")
    for prompt, what in ((False, "music, no prompt: the app's first dance"), (True, f"music and a prompt ({PROMPT!r})")):
        passes = len(plan_guidance(pipe.has_music, prompt and pipe.has_text, N.DEFAULT_GUIDANCE_MUSIC,
                                   N.DEFAULT_GUIDANCE_TEXT).passes)
        print(f"\n## time to a 10-second (300-frame) dance, {what}; {guidance}: {passes} network pass(es) a step\n")
        print(table(["sampler", "steps", "total (s)", "vs DDPM-1000 (medians)", "first preview (ms)"],
                    time_to_result(pipe, configs, repeat, prompt=prompt)))
        print(f"\n{load_average()}")
    print(f"\n## whole songs (windowed generation, dpmpp-{N.DEFAULT_STEPS}, a prompt, {guidance}, fresh processes)\n")
    songs = args.songs or (1 if args.quick else 2)
    rows = []
    for label, secs in ([("3-minute song", 180)] + ([] if args.quick else [("5-minute song", 300)])):
        runs = [whole_song(pipe.path, secs, N.DEFAULT_STEPS, threads, pipe.precision) for _ in range(songs)]
        rows.append([label, runs[0]["frames"], _range([r["seconds"] for r in runs], 1, "{:.1f}"),
                     _range([r["peak_rss_mb"] for r in runs])])
    runs = [mdm_fresh(threads) for _ in range(songs)]
    rows.append(["MDM-sized peer: its 10 s, 50 guided steps (the baseline)", runs[0]["frames"],
                 _range([r["seconds"] for r in runs], 1, "{:.1f}"), _range([r["peak_rss_mb"] for r in runs])])
    print(table(["song", "frames", "time (s)", "peak RSS (MB)"], rows))
    print(f"\n{load_average()}")
    print(f"\n## the requests users make: 10 s of a song at the defaults (dpmpp-{N.DEFAULT_STEPS}, {guidance}, tempo "
          f"lock, foot cleanup), request and sample timed together, taking turns with the baseline\n")
    req_rows, notes = user_request_times(pipe, repeat)
    print(table(["request", "song", "frames generated", "rows a step", "total (s)",
                 "baseline's time / this (round by round)"],
                req_rows))
    print("\nframes generated: at the reference tempo where the lock is on (10 s of song is 300 frames); the song "
          "conditioned and each prompt encoded once, outside the timing (the warm-up round)")
    for n in notes:
        print(f"\n{n}")
    if args.compare_precision:
        seeds = 3 if args.quick else 8
        print(f"\n## network in float32 and in bf16 (the demo song, 10 s, dpmpp-{N.DEFAULT_STEPS}, a prompt, {guidance}, "
              f"{seeds} seeds)\n")
        print(table(["precision", "total (s)", "BAS (FACT)", "BAS (Bailando)", "bone length std (cm)",
                     "foot skating ratio", "joint distance to fp32, mean / max (cm)"],
                    precision_comparison(pipe.path, threads, seeds, repeat)))
    print(f"\nat the end: {load_average()}")


if __name__ == "__main__":
    main()
