"""Feet on songs outside ballroom: the app's dances to rock songs and drum loops, their foot skating beside the
real test dances played at the rate the tempo lock plays each dance.

The skating ratio (:func:`core.metrics.physical.foot_skating_ratio`: low-foot frames whose foot moves faster
than a threshold) rises with the playback rate for any motion, real dances too (the test dances: 0.20 at 1x,
0.33 at 1.6x), and the lock plays a dance to a 140 BPM song about 1.3x as fast as the model made it. So the rule
(the quality check's feet rule, real + 0.05) is read at each song's rate: the anchor is the real test dances played
at :data:`ANCHOR_RATES` (:func:`core.evaluation.tempo.played_at`), interpolated at the song's rate.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

LOOPS = ("loop_amen_full.flac", "loop_breakbeat.flac", "loop_electric.flac", "loop_industrial.flac")
ANCHOR_RATES = (0.6, 0.8, 1.0, 1.25, 1.6)
SKATING_MARGIN = 0.05          # the quality check's feet rule: real + 0.05
SECONDS = 10.0
# dances a song: at 2 a song the mean over the 8 songs read 0.251, at 6 it read 0.275 (the same model and request,
# bench/feet.py --seeds 6): the mean of 16 dances was too loose a figure for a rule it meets within 0.02
SEEDS = 6
START_S = 20.0                 # into each song (a loop shorter than that: from where 10 s still fit)


def outside_ballroom_songs(data_root=None) -> dict[str, Path]:
    """The sectoid rock songs and :data:`LOOPS` of the shared data's ``music`` folder that are there
    (``data_root``: default :func:`core.paths.data_root`)."""
    from core.paths import data_root as default_root
    root = Path(data_root) if data_root is not None else default_root()
    sect = root / "music" / "sectoid"
    out = {p.name: p / "mix.ogg" for p in sorted(sect.iterdir()) if (p / "mix.ogg").exists()} if sect.is_dir() else {}
    loops = root / "music" / "loops_cc0"
    out.update({name: loops / name for name in LOOPS if (loops / name).exists()})
    return out


def real_skating_at_rates(wins, skeleton, fps: float) -> dict[float, float]:
    """The real test windows' mean skating ratio played at each of :data:`ANCHOR_RATES`."""
    from core.evaluation.tempo import played_at
    from core.metrics.physical import foot_skating_ratio
    n = int(round(SECONDS * fps))
    return {r: float(np.mean([foot_skating_ratio(played_at(w.source, w.start_frame, n, r), skeleton, fps)
                              for w in wins])) for r in ANCHOR_RATES}


def feet_outside_ballroom(pipe, gen, wins, data_root=None, seeds: int = SEEDS) -> dict:
    """Each song's found tempo, the lock's rate, skating as the app cleans it (its own request: the lock plants the
    feet where the dance was made and on the song's clock) and as sampled, the real dances' skating at that rate
    and the lowest foot; and over the songs the means and how many are within the rule. ``gen`` is a
    :class:`core.evaluation.dance._Generator`: every dance, as sampled and as the app cleans it, is judged
    a person's in its ``judged``."""
    from core.diffusion.tempo_lock import RATE_RANGE
    from core.features.audio import load_audio
    from core.metrics.physical import foot_skating_ratio
    from core.plausibility import judge
    sk, fps = pipe.skeleton, pipe.fps
    n = int(round(SECONDS * fps))
    ref = pipe.reference_tempo()
    anchor = real_skating_at_rates(wins, sk, fps)
    feet = [i for i, name in enumerate(sk.joint_names) if "toe" in name.lower() or "foot" in name.lower()]
    songs = {}
    for name, path in outside_ballroom_songs(data_root).items():
        clip = load_audio(path)
        music = pipe.music_condition(clip)
        bpm = 60.0 / float(np.median(np.diff(music.beats))) if len(music.beats) > 1 else float("nan")
        rate = float(np.clip(bpm / ref, *RATE_RANGE)) if np.isfinite(bpm) else 1.0
        start = min(START_S, max(0.0, clip.duration - SECONDS - 1.0))
        cleaned, raw, lowest = [], [], []
        for seed in range(seeds):
            raw_p = gen(n, music, start=start, seed=seed, raw=True)[1]                   # as sampled
            app = pipe.request(n, music=music, music_start=start,                       # the app's request
                               settings=gen.s.sampling.replaced(seed=seed, tempo_lock=True))
            out = pipe.sample(app).positions[0]
            gen.judged.append(judge(out, sk, fps))          # what the app shows is judged a person's, too
            cleaned.append(foot_skating_ratio(out, sk, fps))
            raw.append(foot_skating_ratio(raw_p, sk, fps))
            lowest.append(float(out[:, feet, 1].min()))
        real = float(np.interp(rate, ANCHOR_RATES, [anchor[r] for r in ANCHOR_RATES]))
        songs[name] = {"bpm": bpm, "rate": rate, "skating": float(np.mean(cleaned)),
                       "skating_as_sampled": float(np.mean(raw)), "real_at_rate": real,
                       "within": bool(np.mean(cleaned) <= real + SKATING_MARGIN), "lowest_foot_m": min(lowest)}
    vals = list(songs.values())
    return {"reference_bpm": float(ref), "real_at_rates": {f"{r:g}": v for r, v in anchor.items()}, "songs": songs,
            "skating_mean": float(np.mean([v["skating"] for v in vals])) if vals else float("nan"),
            "real_at_rate_mean": float(np.mean([v["real_at_rate"] for v in vals])) if vals else float("nan"),
            "within": int(sum(v["within"] for v in vals)), "of": len(vals)}
