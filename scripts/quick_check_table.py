"""One Markdown table of several bench/quality.py results (the A/B reports in bench/reports/ab/).

    python scripts/quick_check_table.py NAME=path/to/results.json [NAME=...]

Each row is one run: the tempo ratios (mean joint speed, speed centroid, minima; the real dances played
alike beside), the style from the music, in-betweening against linear interpolation, bones, feet and root,
the forecasting seam.
"""
from __future__ import annotations

import json
import sys


def _f(x, nd=2):
    return "–" if x is None else f"{x:.{nd}f}"


def row(name: str, r: dict) -> str:
    m = r["metrics"]
    t = m.get("tempo", {})
    tm, tr = t.get("model", {}), t.get("real", {})

    tt = t.get("model_beats_tracked", {})

    def tempo(k):
        if k not in tm:
            return "–"
        tracked = f", tracked {tt[k]['ratio']:.2f}" if k in tt else ""
        return f"{tm[k]['ratio']:.2f} ± {tm[k]['se']:.2f} ({tr[k]['ratio']:.2f}{tracked})"
    ib = m.get("inbetweening", {})
    b, fr = m.get("bones", {}), m.get("feet_root", {})
    fc = m.get("forecasting", {})
    return " | ".join([
        name, tempo("mean_speed"), tempo("speed_centroid"), tempo("minima_rate"),
        _f(m.get("style_from_music", {}).get("share")),
        f"{_f(ib.get('every_15', {}).get('ratio'))} / {_f(ib.get('every_30', {}).get('ratio'))}",
        _f(ib.get("cmu_01_every_30", {}).get("ratio")),
        f"{_f(b.get('mean_cm'))} / {_f(b.get('worst_bone_cm'))}",
        f"{_f(fr.get('skating_model'))} ({_f(fr.get('skating_model_without_cleanup'))}; real {_f(fr.get('skating_real'))})",
        f"{_f(fr.get('jitter_model_cm'))} (real {_f(fr.get('jitter_real_cm'))})",
        f"{_f(fc.get('max_seam_speed_mps'))} (p99 {_f(fc.get('real_p99_mps'))})",
    ])


HEADER = ("| run | tempo: mean speed 1.25x/0.8x (real; beats tracked again) | speed centroid | minima rate | style from music "
          "| in-betweening 15 / 30, x linear | CMU 30, x linear | bones mean / worst cm | skating with cleanup "
          "(without; real) | root jitter cm/frame² (real) | forecast seam m/s (real p99) |\n"
          "|" + "---|" * 11)


def main(argv) -> int:
    print(HEADER)
    for arg in argv:
        name, _, path = arg.partition("=")
        with open(path) as f:
            print("| " + row(name, json.load(f)) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
