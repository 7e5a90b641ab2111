"""Each motion source's scale and pace after retargeting, the checks behind the multi-source corpus.

    python scripts/check_motion_sources.py [--fps 30] [--out FILE.md]

Per source (:mod:`core.data.motion_corpus`): the body's height (from its bones) and leg length, the head's height
above the feet (90th percentile over frames), the feet's swings per second and their speed; exits with status 1
naming the source whose body is not a person's size (:mod:`core.data.body_checks`). For the salsa, the frame-rate
question: the same takes read at the header's 120 fps and at 60 fps, the tempo their forward-back sway implies
(eight beats a sway in a basic) against salsa's 160-220 BPM, the foot swings in a sway and the feet's speed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from _common import load_average, machine, table  # noqa: E402

from core.data.body_checks import (  # noqa: E402
    BodyScaleError,
    body_measures,
    check_body_scale,
    foot_swings,
    forward_sway_hz,
)
from core.data.motion_corpus import SOURCE_IDS, _source_files, load_source_clip  # noqa: E402
from core.paths import data_root  # noqa: E402

SALSA_BEATS_PER_SWAY = 8        # a basic: forward break on 1, back to the centre on 3, back break on 5, centre on 7
SALSA_BPM = (160, 220)


def salsa_rates(files, fps: float) -> list[list[str]]:
    """Rows: each way of reading the salsa takes' frames, the tempo their forward-back sway implies, the foot swings
    in one sway (a basic has four long ones: the breaks and the closes) and the feet's speed."""
    from core.data.cmu_salsa import load_cmu_salsa
    rows = []
    for read_fps in (120.0, 60.0):
        clips = [load_cmu_salsa(p, fps=fps, source_fps=read_fps).positions for p in files]
        sway = np.array([forward_sway_hz(c, fps) for c in clips])
        swings = [foot_swings(c, fps) for c in clips]
        per_sway = np.array([s["swings_per_s"] for s in swings]) / sway
        speed = np.array([s["swing_speed_p99_mps"] for s in swings])
        bpm = sway * 60 * SALSA_BEATS_PER_SWAY
        inside = np.mean((bpm >= SALSA_BPM[0]) & (bpm <= SALSA_BPM[1]))
        rows.append([f"{read_fps:g}", f"{np.median(sway):.3f}", f"{np.median(bpm):.0f} ({np.percentile(bpm, 25):.0f}-"
                     f"{np.percentile(bpm, 75):.0f})", f"{100 * inside:.0f} %", f"{np.median(per_sway):.1f}",
                     f"{np.median(speed):.2f}"])
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--out", default=None, help="also write the tables to this Markdown file")
    args = ap.parse_args(argv)
    files = _source_files(data_root())
    rows, failures = [], []
    for s in SOURCE_IDS:
        ms, sw = [], []
        for p in files[s]:
            clip = load_source_clip(s, p, args.fps)
            try:
                check_body_scale(f"{s}/{clip.name}", clip.positions)
            except BodyScaleError as e:
                failures.append(str(e))
            ms.append(body_measures(clip.positions))
            sw.append(foot_swings(clip.positions, args.fps))

        def span(key, rows=ms, fmt="{:.2f}"):
            v = [m[key] for m in rows]
            return f"{fmt.format(min(v))}-{fmt.format(max(v))}"
        rows.append([s, str(len(ms)), span("height_m"), span("leg_m"), span("head_p90_m"),
                     f"{np.median([w['swings_per_s'] for w in sw]):.2f}",
                     f"{np.median([w['swing_speed_p99_mps'] for w in sw]):.2f}"])
        print(rows[-1], flush=True)
    text = [f"`python scripts/check_motion_sources.py {' '.join(argv if argv is not None else sys.argv[1:])}`, "
            f"{machine()}, {load_average()}.", "", "## Scale after retargeting", "",
            table(["source", "clips", "height m (bones)", "leg m", "head above feet, p90 m", "foot swings / s (median)",
                   "foot speed p99 m/s (median)"], rows), "",
            "## The salsa's frame rate", "",
            table(["read at fps", "forward-back sway Hz (median)", "implied BPM (8 beats a sway; median, quartiles)",
                   f"takes within {SALSA_BPM[0]}-{SALSA_BPM[1]} BPM", "foot swings a sway", "foot speed p99 m/s"], salsa_rates(files["cmu_salsa"], args.fps))]
    out = "\n".join(text) + "\n"
    print(out)
    if args.out:
        Path(args.out).write_text(out)
    for f in failures:
        print("error:", f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
