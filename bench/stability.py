"""Long dances and live takes, judged at their end: size, height, floor and reach block by block.

    python bench/stability.py [--seconds 180] [--block 30] [--songs war_of_freedom,DANCE_W_6] [--variants]
                              [--diagnose 90] [--live 40 --live-block 8 --input file:PATH] [--threads 1]

For each song (a Sectoid song the model never heard, or a held-out ballroom test dance's song) a dance at the
request defaults is generated and cut into blocks: the mean bone length against the first block's (bar: within
3 %), the pelvis height against the first block's (bar: within 5 cm), the farthest joint from the root (bar: 3 m)
and core.plausibility's judgement of the whole dance. ``--variants`` adds the same dance as it was made before
the fix (the seam read by the pin channel, no character), and with each half of the fix alone. ``--diagnose N``
prints, window by window, where size and height enter a chain of N seconds: the seed as the next window receives
it, the normaliser's round trip, the window's new frames, and what the tempo lock's warp and the foot cleanup
change. ``--live`` runs a live session on an input in real time (``file:PATH`` plays a file as the input) and
judges it per ``--live-block`` seconds beside its latency. A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import tempfile
import time

import numpy as np
from _common import load_average, machine, table

from core.paths import data_root  # noqa: E402
from core.plausibility import judge  # noqa: E402

BARS = {"bone": 0.03, "pelvis_m": 0.05, "reach_m": 3.0}
VARIANTS = ("shipped", "before the fix", "character only", "seam not read only")


def _song(name: str):
    """A song's path and where its dance starts: a Sectoid song (never heard in training), a test dance's song, or
    an audio file's path (e.g. several songs one after another, for a 10-minute dance)."""
    from pathlib import Path
    if Path(name).is_file():
        return Path(name), 0.0
    d = data_root()
    if name.startswith("DANCE_"):
        import json
        cfg = json.loads((d / "dance" / "dance_with_melody" / name / "config.json").read_text())
        return d / "dance" / "dance_with_melody" / name / "audio.mp3", float(cfg["start_position"]) / 25.0
    return d / "music" / "sectoid" / name / "mix.ogg", 0.0


@contextlib.contextmanager
def variant(pipe, name: str):
    """The request path as one variant makes it (``shipped``: as it is)."""
    import core.diffusion.sampler as S
    import core.diffusion.tempo_lock as T
    stream, on_char, char = S._stream, T.on_character, pipe.character
    read_seam = name in ("before the fix", "character only")
    no_char = name in ("before the fix", "seam not read only")

    def patched(model, schedule, normalizer, r, *a, **k):
        return stream(model, schedule, normalizer, dataclasses.replace(
            r, seam=0 if read_seam else r.seam, character=None if no_char else r.character), *a, **k)
    try:
        S._stream = patched
        if no_char:
            T.on_character = lambda p, c, k, seam=0: p
        yield
    finally:
        S._stream, T.on_character, pipe.character = stream, on_char, char


def blocks(p: np.ndarray, parents, n: int) -> list[dict]:
    par = np.array([max(v, 0) for v in parents])
    out = []
    for s in range(0, p.shape[0] - n // 2, n):
        q = p[s:s + n]
        out.append({"start_s": s, "bone": float(np.linalg.norm(q - q[:, par], axis=-1)[:, 1:].mean()),
                    "pelvis": float(q[:, 0, 1].mean()), "reach": float(np.linalg.norm(q - q[:, :1], axis=-1).max()),
                    "low_foot": float(q[:, [7, 8, 10, 11], 1].min(axis=1).mean())})
    return out


def block_rows(bl: list[dict], fps: float) -> tuple[list[list], bool]:
    rows, ok = [], True
    b0, h0 = bl[0]["bone"], bl[0]["pelvis"]
    for b in bl:
        db, dh = b["bone"] / b0 - 1, b["pelvis"] - h0
        good = abs(db) <= BARS["bone"] and abs(dh) <= BARS["pelvis_m"] and b["reach"] <= BARS["reach_m"]
        ok &= good
        rows.append([f"{b['start_s'] / fps:.0f} s", f"{b['bone']:.4f}", f"{100 * db:+.1f} %", f"{b['pelvis']:.3f}",
                     f"{100 * dh:+.1f} cm", f"{b['reach']:.2f}", f"{b['low_foot']:.3f}", "yes" if good else "NO"])
    return rows, ok


HEAD = ["block from", "mean bone (m)", "vs first", "pelvis (m)", "vs first", "farthest joint (m)",
        "lowest foot, mean (m)", "within the bars"]


def offline(pipe, songs, seconds: float, block_s: float, variants) -> None:
    n = int(round(seconds * pipe.fps))
    for song in songs:
        path, start = _song(song)
        music = pipe.music_condition(path)
        for v in variants:
            with variant(pipe, v):
                t0 = time.perf_counter()
                res = pipe.sample(pipe.request(n, music=music, music_start=start))
                took = time.perf_counter() - t0
            p = res.positions[0]
            rows, ok = block_rows(blocks(p, pipe.skeleton.parents, int(block_s * pipe.fps)), pipe.fps)
            j = judge(p, pipe.skeleton, pipe.fps)
            print(f"\n### {song}, {seconds:g} s at the defaults, {v} ({took:.1f} s to make)\n")
            print(table(HEAD, rows))
            print(f"\nall blocks within the bars: {'yes' if ok else 'NO'}; the whole dance: {j.line()}")


def diagnose(pipe, song: str, seconds: float) -> None:
    """Window by window: what the seed carries in, what the window adds, what the warp and the cleanup change."""
    import core.diffusion.long as L
    from core.motion_repr import positions_to_features
    par = np.array([max(v, 0) for v in pipe.skeleton.parents])

    def bone(p):
        return float(np.linalg.norm(p - p[:, par], axis=-1)[:, 1:].mean())
    path, start = _song(song)
    music = pipe.music_condition(path)
    for v in ("before the fix", "shipped"):
        seen = []
        orig = L.sample_stream

        def spy(model, schedule, normalizer, sub, device, precision, _orig=orig, seen=seen):
            res = yield from _orig(model, schedule, normalizer, sub, device, precision)
            seen.append((sub, res))
            return res
        L.sample_stream = spy
        try:
            with variant(pipe, v):
                req = pipe.request(int(seconds * pipe.fps), music=music, music_start=start, plant_feet=False)
                pipe.sample(req)
        finally:
            L.sample_stream = orig
        rows = []
        for w, (sub, res) in enumerate(seen):
            p = res.positions[0].astype(np.float64)
            k = int(sub.constraint.mask.all(axis=1).sum()) if sub.constraint is not None else 0
            seed = np.asarray(sub.constraint.values, np.float64).reshape(-1, *p.shape)[0][:k] if k else None
            trip = pipe.normalizer.denormalize(pipe.normalizer.normalize(positions_to_features(seed))) if k else None
            rt = float(np.abs(trip - positions_to_features(seed)).max()) if k else float("nan")
            new = p[k:]
            rows.append([w, k, f"{bone(seed):.4f}" if k else "-", f"{seed[:, 0, 1].mean():.3f}" if k else "-",
                         f"{rt:.1e}" if k else "-", f"{bone(new[:20]):.4f}", f"{bone(new[-20:]):.4f}",
                         f"{new[:20, 0, 1].mean():.3f}", f"{new[-20:, 0, 1].mean():.3f}"])
        print(f"\n### the chain window by window, {song}, {seconds:g} s at reference time, {v}\n")
        print(table(["window", "seed frames", "seed mean bone (m)", "seed pelvis (m)",
                     "normaliser round trip, max (m)", "new frames' bone, first 20", "last 20",
                     "new frames' pelvis, first 20", "last 20"], rows))
    # what the lock's warp back and the foot cleanup do to the bones of a finished dance
    req = pipe.request(int(30 * pipe.fps), music=music, music_start=start, plant_feet=False)
    inner = req.tempo_lock.inner(req)
    at_ref = pipe.sample(inner).positions
    back = req.tempo_lock.back(at_ref)
    from core.foot_cleanup import FootPlanting
    planted = FootPlanting.for_skeleton(pipe.skeleton, pipe.fps)(back[0])
    print(f"\ntempo lock's warp back: mean bone {bone(at_ref[0]):.5f} m at reference time, {bone(back[0]):.5f} m on "
          f"the song's clock; the foot cleanup: {bone(planted):.5f} m (30 s of {song}). Recentring moves x and z only.")


def live(pipe, source: str, seconds: float, block_s: float) -> None:
    from core.live.inputs import open_input
    from core.live.session import LiveOptions, LiveSession
    out = tempfile.mkdtemp(prefix="mofusion-stability-")
    session = LiveSession(pipe, open_input(source), f"{out}/take.mofusion", LiveOptions(seconds=seconds))
    session.prepare()
    session.start()
    result = session.run_headless()
    p = session.player.motion()
    lat = np.asarray(result.stats.latencies)
    rows, ok = block_rows(blocks(p, pipe.skeleton.parents, int(block_s * pipe.fps)), pipe.fps)
    j = judge(p, pipe.skeleton, pipe.fps)
    print(f"\n### live, {seconds:g} s of {source}, judged per {block_s:g} s\n")
    print(table(HEAD, rows))
    print(f"\nall blocks within the bars: {'yes' if ok else 'NO'}; the take: {j.line()}")
    print(f"latency p50 {np.percentile(lat, 50):.3f} s, p95 {np.percentile(lat, 95):.3f} s, "
          f"{result.stats.overruns} overruns, {p.shape[0]} frames")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=180.0)
    ap.add_argument("--block", type=float, default=30.0)
    ap.add_argument("--songs", default="war_of_freedom,DANCE_W_6",
                    help="Sectoid song names, test dances (DANCE_W_6) or audio files, comma-separated")
    ap.add_argument("--variants", action="store_true", help="also the dance as made before the fix and each half")
    ap.add_argument("--diagnose", type=float, default=0.0, help="seconds of a chain to follow window by window")
    ap.add_argument("--live", type=float, default=0.0, help="seconds of a live session")
    ap.add_argument("--live-block", type=float, default=8.0)
    ap.add_argument("--input", default=None, help="live input (default: file:<a Sectoid song>)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    from core.pipeline import Pipeline
    pipe = Pipeline.from_checkpoint(device="cpu", threads=args.threads)
    print(f"# Stability: {machine()}; {load_average()}\n\nCommand: `python bench/stability.py "
          f"{' '.join(argv if argv is not None else sys.argv[1:])}`")
    songs = [s for s in args.songs.split(",") if s]
    if args.seconds > 0:
        offline(pipe, songs, args.seconds, args.block, VARIANTS if args.variants else ("shipped",))
    if args.diagnose > 0:
        diagnose(pipe, songs[0], args.diagnose)
    if args.live > 0:
        live(pipe, args.input or f"file:{_song('escape_from_chaosland')[0]}", args.live, args.live_block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
