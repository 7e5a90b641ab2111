"""Does a tempo-locked dance move at its style's pace? Mean joint speed against the real dance's, per test song.

    python bench/style_pace.py [--checkpoint DIR] [--threads 1] [--tempi '{"waltz": 121, ...}']

For each test dance (one 10 s window from its start): the real dance's mean joint speed, and that of a dance made
to its song with its style's prompt at the app's defaults (tempo lock on), the beats tracked at the style's level
as `mofusion sample` tracks them. ``--tempi`` replaces the checkpoint's reference tempi (``conditioning.
style_tempo``) for a second column, e.g. the values it had before. A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np
from _common import ROOT, load_average, machine, table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--tempi", help="JSON reference tempi to compare with the checkpoint's")
    args = ap.parse_args(argv)
    from core.evaluation.dance import _corpus, test_windows
    from core.evaluation.tempo import pace
    from core.pipeline import Pipeline
    pipe = Pipeline.from_checkpoint(args.checkpoint, device="cpu", threads=args.threads)
    own = dict(pipe.checkpoint_config.style_tempo)
    variants = [("checkpoint's", own)] + ([("given", json.loads(args.tempi))] if args.tempi else [])
    rows = []
    for w in test_windows(_corpus(cache_dir=ROOT / ".cache" / "corpus"), 300, 1):
        row = [w.song, w.style, f"{pace(w.positions, 30.0)['mean_speed']:.3f}"]
        prompt = pipe.checkpoint_config.prompt_of(w.style)     # the style menu's ("a waltz")
        for _, tempi in variants:
            pipe.checkpoint_config = dataclasses.replace(pipe.checkpoint_config, style_tempo=tempi)
            music = pipe.music_condition(w.audio, style=w.style)
            req = pipe.request(300, music, w.song_start_s, prompt, seed=0)
            p = pipe.sample(req).positions[0]
            row.append(f"{pace(p, 30.0)['mean_speed']:.3f} (ref {pipe.reference_tempo(prompt):.0f}, "
                       f"song {60 / np.median(np.diff(music.beats)):.0f})")
        rows.append(row)
        print(f"{w.song} done", flush=True)
    heads = ["song", "style", "real m/s"] + [f"{name} tempi: m/s (ref BPM, song BPM)" for name, _ in variants]
    print(table(heads, rows))
    print(f"\n{machine()}; {load_average()}; checkpoint {args.checkpoint or 'bundled'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
