"""What the diffusion model learns from motion without music: the A/B of issue 32 (salsa as a style of its own).

    python bench/motion_ab.py --checkpoint DIR [--checkpoint DIR ...] [--threads 1] [--out FILE]

For each checkpoint, the diffusion model alone (no in-betweener, no curve):

- **salsa prompt**: "a salsa" with each test song (one 10 s window each, the app's defaults), judged by a style
  classifier fitted on the ballroom training dances' windows and the salsa's training takes' windows; the same
  songs with the songs' own style prompt beside it (does the salsa take the ballroom styles' place?). The anchor:
  the classifier on real held-out windows (the test dances, the salsa's dance 05), printed first;
- **in-betweening of unseen salsa**: keys every 15 / 30 frames on crops of the held-out salsa dance 05, every frame
  between them sampled from noise (``inbetween_strength`` 1, one candidate), mean joint error over the free frames
  against linear interpolation's; the same on the test dances' windows with their songs.

`bench/quality.py --quick --checkpoint DIR` gives the other rows (tempo, bones, feet, seam) of each arm. Prints a
table and writes it as Markdown; a benchmark never asserts.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import ROOT, machine

from core.constraints import Constraint  # noqa: E402
from core.evaluation.dance import _corpus, held_out_motion, style_training_windows, test_windows  # noqa: E402
from core.evaluation.metric_families import keyframe_frames  # noqa: E402
from core.evaluation.style import StyleClassifier, windows  # noqa: E402
from core.metrics.editing import inbetween_error, linear_interpolation  # noqa: E402
from core.pipeline import Pipeline  # noqa: E402
from core.request_settings import RequestSettings  # noqa: E402

N = 300          # 10 s windows, as bench/quality.py


def _salsa_windows(n: int) -> list[np.ndarray]:
    from core.data.motion_corpus import styled_motion_examples
    from core.paths import data_root
    extra, _ = styled_motion_examples(data_root(), ["cmu_salsa"], cache_dir=ROOT / ".cache" / "corpus")
    out = []
    for e in extra:
        out += windows(e.positions, n, n // 2)
    return out


def _dance(pipe, window, prompt: str, seed: int) -> np.ndarray:
    """10 s of dance to a test window's song at the app's defaults, with ``prompt``."""
    req = pipe.request(N, music=window.music, music_start=0.0, text=prompt, settings=RequestSettings(seed=seed))
    return pipe.sample(req).positions[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", action="append", required=True, help="a checkpoint folder (repeat for each arm)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--salsa-crops", type=int, default=6)
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "ab" / "motion_sources.md"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    corpus = _corpus(None, ROOT / ".cache" / "corpus")
    tr_x, tr_y, te_x, te_y = style_training_windows(corpus, N)
    salsa_train = _salsa_windows(N)
    clf = StyleClassifier.fit(tr_x + salsa_train, tr_y + ["salsa"] * len(salsa_train), 30.0)
    salsa_test = held_out_motion("cmu_salsa", None, N, 16)
    anchor_ballroom = np.mean([p == t for p, t in zip(clf.predict(te_x), te_y, strict=True)])
    anchor_not_salsa = np.mean([p != "salsa" for p in clf.predict(te_x)])
    anchor_salsa = np.mean([p == "salsa" for p in clf.predict(salsa_test)])
    lines = [f"Anchor (real held-out windows of 10 s): test dances given their own style {anchor_ballroom:.2f} "
             f"({len(te_x)} windows), not taken for salsa {anchor_not_salsa:.2f}; the salsa's dance 05 taken for "
             f"salsa {anchor_salsa:.2f} ({len(salsa_test)} windows)."]
    print(lines[0])

    wins = test_windows(corpus, N, 1)
    crops = held_out_motion("cmu_salsa", None, 240, args.salsa_crops)
    header = ["checkpoint", "'a salsa' on the test songs: taken for salsa", "their own style's prompt: own style",
              "own style's prompt: taken for salsa", "salsa 05 keys 15 (x linear)", "salsa 05 keys 30",
              "test dances keys 15", "test dances keys 30"]
    rows = []
    for ck in args.checkpoint:
        pipe = Pipeline.from_checkpoint(ck, device="cpu", threads=args.threads)
        defaults = RequestSettings()
        salsa = [_dance(pipe, w, "a salsa", i) for i, w in enumerate(wins)]
        own = [_dance(pipe, w, pipe.checkpoint_config.prompt_of(w.style) or f"a {w.style}", i)
               for i, w in enumerate(wins)]
        p_salsa, p_own = clf.predict(salsa), clf.predict(own)
        cells = [Path(ck).name if Path(ck).name not in ("", "final") else str(ck),
                 f"{np.mean([p == 'salsa' for p in p_salsa]):.2f} ({', '.join(p_salsa)})",
                 f"{np.mean([p == w.style for p, w in zip(p_own, wins, strict=True)]):.2f}",
                 f"{np.mean([p == 'salsa' for p in p_own]):.2f}"]
        for items in ([(c, None) for c in crops], [(w.positions[:240], w.music) for w in wins]):
            for spacing in (15, 30):
                ratios = []
                for i, (real, music) in enumerate(items):
                    keys = keyframe_frames(real.shape[0], spacing)
                    req = pipe.request(real.shape[0], music=music, music_start=0.0,
                                       settings=defaults.replaced(seed=i, inbetween_strength=1.0, candidates=1),
                                       constraint=Constraint.keyframes(real, keys))
                    got = pipe.sample(req).positions[0]
                    ratios.append(inbetween_error(got, real, keys) / inbetween_error(linear_interpolation(real, keys),
                                                                                     real, keys))
                cells.append(f"{np.mean(ratios):.3f} +- {np.std(ratios, ddof=1) / np.sqrt(len(ratios)):.3f}")
        rows.append(cells)
        print(" | ".join(cells), flush=True)
    table = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]
    text = "\n".join([
        "# Motion without music in the diffusion model's training: salsa as a style of its own", "",
        f"`python bench/motion_ab.py {' '.join(argv if argv is not None else sys.argv[1:])}`, {machine()}; "
        f"{time.perf_counter() - t0:.0f} s. The diffusion model alone (strength 1, one candidate), the app's defaults "
        "otherwise; the style classifier of bench/quality.py's style checks with the salsa as a fifth class.", "",
        lines[0], "", *table, ""])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"\nreport: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
