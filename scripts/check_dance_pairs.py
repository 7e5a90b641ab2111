"""Check the Dance-with-Melody pairs: is the motion aligned with its song in a way a model can learn?

    python scripts/check_dance_pairs.py [--root DIR] [--out docs/data] [--draws 32] [--null 50]

Runs ``core.data.pair_check`` on every folder that holds a song (one worker process: the machine is shared)
and writes ``dance_pairs.md`` (per-dance table, summary per style, the findings) and ``dance_pairs.json``
(every number, and the offsets and time scale recommended for training). Only derived statistics are
written: no audio, no motion.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

STYLE_ORDER = ["waltz", "cha-cha", "rumba", "tango"]


def _load(folder: str):
    from core.data.dance_melody import load_dance_melody
    from core.features.audio import load_audio

    clip = load_dance_melody(folder)
    song = load_audio(clip.music, max_seconds=None)
    return clip, song


def _check_one(args):
    folder, draws, null = args
    from core.data.pair_check import check_pair

    clip, song = _load(folder)
    res = check_pair(clip.positions, clip.fps, song.samples, song.sr, clip.meta["music_offset_s"],
                     clip.meta["style"], n_draws=draws, n_null=null)
    return clip.name, res


def _rescale_one(args):
    """The pooled time scale, and the dance's own annotated span ((end - start) / frames) as a scale."""
    folder, beats_song, bars_song, scale, draws = args
    from core.data.dance_melody import SOURCE_FPS, load_dance_melody
    from core.data.pair_check import rescaled_check

    clip = load_dance_melody(folder)
    off = clip.meta["music_offset_s"]
    span = (clip.meta["song_end_s"] - off) * SOURCE_FPS / clip.meta["source_frames"]
    res = rescaled_check(clip.positions, clip.fps, off, beats_song, bars_song, scale, n_draws=draws)
    res["span"] = rescaled_check(clip.positions, clip.fps, off, beats_song, bars_song, span, n_draws=draws)
    return clip.name, res


# ------------------------------------------------------------------------------------------- statistics


def mean_se(values) -> tuple[float, float, int]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return float("nan"), float("nan"), 0
    se = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(v.mean()), se, int(v.size)


def fmt_mse(values, digits: int = 3, signed: bool = False) -> str:
    m, se, n = mean_se(values)
    if n == 0:
        return "-"
    f = f"{{:{'+' if signed else ''}.{digits}f}}"
    return f.format(m) + (f" ± {se:.{digits}f}" if np.isfinite(se) else "")


def circ_stats(fractions) -> dict:
    """Across-dance clustering of phases given as fractions of a cycle: R, mean phase, Rayleigh p."""
    from core.data.pair_check import phase_locking

    f = np.asarray([x for x in fractions if x is not None and np.isfinite(x)], dtype=np.float64) % 1.0
    return phase_locking(f)


def binom_tail(k: int, n: int, p: float = 0.05) -> float:
    """P(X >= k) for X ~ Binomial(n, p): how surprising k 'significant' dances out of n are under no effect."""
    return float(sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k, n + 1)))


def pooled_scale(results: dict, names, key: str, n_boot: int = 1000, seed: int = 0) -> dict:
    """The time scale maximising the summed Rayleigh Z over ``names`` (``_arrays[key]``), with a bootstrap
    over dances for its standard error and 95 % interval."""
    from core.data.pair_check import SCALES

    z = np.array([results[n]["_arrays"][key] for n in names])
    best = float(SCALES[int(np.argmax(z.sum(axis=0)))])
    one = int(np.argmin(np.abs(SCALES - 1.0)))
    rng = np.random.default_rng(seed)
    boots = np.array([SCALES[int(np.argmax(z[rng.integers(0, len(names), len(names))].sum(axis=0)))]
                      for _ in range(n_boot)])
    return {"scale": best, "se": float(boots.std(ddof=1)), "ci95": [float(np.quantile(boots, 0.025)),
                                                                     float(np.quantile(boots, 0.975))],
            "z_sum_at_best": float(z.sum(axis=0).max()), "z_sum_at_1": float(z.sum(axis=0)[one]), "n": len(names)}


def wrong_song_control(results: dict, groups: dict) -> dict:
    """Each dance's kinematic beats against the bars of the next dance of its style (that dance's song and
    offset): what bar locking a dancer holding a steady tempo gets from a song of the same style it was not
    danced to. Per style: the per-dance R and Rayleigh p, and whether the phases cluster across dances."""
    from core.data.pair_check import beat_phases, phase_locking

    out = {}
    for g, names in groups.items():
        if g == "all" or len(names) < 3:
            continue
        rows = {}
        for i, n in enumerate(names):
            other = names[(i + 1) % len(names)]
            a, b = results[n]["_arrays"], results[other]["_arrays"]
            song_t = results[other]["offset_s_given"] + a["minima"]
            rows[n] = {"song_of": other, **phase_locking(beat_phases(song_t, b["bars_song"]))}
        # tempo following: the motion's frequency against its own song's and the other song's (same grid)
        f_mot = np.array([results[n]["tempo"]["motion_freq_hz"] for n in names])
        q = np.array([results[n]["tempo"]["motion_period_beats"] for n in names])
        own = np.array([1.0 / (results[n]["tempo"]["beat_period_s"]) for n in names]) / q
        nxt = np.roll(own * q, -1) / q
        tempo = {"r_own": float(np.corrcoef(f_mot, own)[0, 1]), "r_other": float(np.corrcoef(f_mot, nxt)[0, 1]),
                 "median_abs_log_ratio_own": float(np.median(np.abs(np.log(f_mot / own)))),
                 "median_abs_log_ratio_other": float(np.median(np.abs(np.log(f_mot / nxt))))}
        out[g] = {"pairs": rows, "tempo_following": tempo,
                  "R_mean": float(np.mean([r["R"] for r in rows.values()])),
                  "n_p_below_0_05": int(sum(r["p"] < 0.05 for r in rows.values())),
                  "phase_clustering": circ_stats([r["phase"] for r in rows.values()])}
    return out


# ----------------------------------------------------------------------------------------------- report


def _g(d, *path, default=float("nan")):
    for k in path:
        if d is None or k not in d:
            return default
        d = d[k]
    return d


def per_dance_table(results: dict, rescaled: dict) -> list[str]:
    head = ("| dance | style | s | offset s | BPM default / tuned | minima /s | minima /beat | "
            "R beat (p) | R bar (p) | R bar rescaled (p) | FACT true-shifted (z) | Bailando true-shifted (z) | "
            "motion period, beats | motion/music | best scale | lag s (p) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for name, r in results.items():
        rs = rescaled.get(name)
        lines.append(
            f"| {name} | {r['style']} | {r['duration_s']:.0f} | {r['offset_s_given']:.2f} | "
            f"{r['default']['tempo_bpm']:.1f} / {r['tuned']['tempo_bpm']:.1f} | {r['minima_per_s']:.2f} | "
            f"{r['minima_per_beat']:.2f} | {r['tuned']['locking']['R']:.2f} ({r['tuned']['locking']['p']:.2g}) | "
            f"{r['bars']['locking']['R']:.2f} ({r['bars']['locking']['p']:.2g}) | "
            f"{_g(rs, 'bars', 'locking', 'R'):.2f} ({_g(rs, 'bars', 'locking', 'p'):.2g}) | "
            f"{r['default']['bas']['fact']['diff']:+.3f} ({r['default']['bas']['fact']['z']:+.1f}) | "
            f"{r['default']['bas']['bailando']['diff']:+.3f} ({r['default']['bas']['bailando']['z']:+.1f}) | "
            f"{r['tempo']['motion_period_beats']} | {r['tempo']['motion_over_music']:.3f} | "
            f"{r['tempo']['grid_best_scale']:.4f} | {r['lag']['lag_s']:+.2f} ({r['lag']['p']:.2f}) |")
    return lines


def summary_rows(results: dict, rescaled: dict, groups: dict) -> list[str]:
    metrics = [
        ("minima per second", lambda r, s: r["minima_per_s"], 2, False),
        ("minima per tracked beat (default tracker)", lambda r, s: r["minima_per_beat"], 2, False),
        ("minima per beat (tuned tracker)", lambda r, s: r["tuned"]["minima_per_beat"], 2, False),
        ("tempo, default tracker (BPM)", lambda r, s: r["default"]["tempo_bpm"], 1, False),
        ("tempo, tuned tracker (BPM)", lambda r, s: r["tuned"]["tempo_bpm"], 1, False),
        ("FACT BAS true - shifted, default beats", lambda r, s: r["default"]["bas"]["fact"]["diff"], 3, True),
        ("Bailando BAS true - shifted, default beats", lambda r, s: r["default"]["bas"]["bailando"]["diff"], 3, True),
        ("FACT BAS true - shifted, tuned beats", lambda r, s: r["tuned"]["bas"]["fact"]["diff"], 3, True),
        ("Bailando BAS true - shifted, tuned beats", lambda r, s: r["tuned"]["bas"]["bailando"]["diff"], 3, True),
        ("FACT BAS true - shifted, bars", lambda r, s: _g(r, "bars", "bas", "fact", "diff"), 3, True),
        ("Bailando BAS true - shifted, bars", lambda r, s: _g(r, "bars", "bas", "bailando", "diff"), 3, True),
        ("FACT BAS true - shifted, half-beats", lambda r, s: r["half_beats"]["bas"]["fact"]["diff"], 3, True),
        ("FACT BAS true - shifted, lag-corrected", lambda r, s: _g(r, "corrected", "bas", "fact", "diff"), 3, True),
        ("Bailando BAS true - shifted, lag-corrected",
         lambda r, s: _g(r, "corrected", "bas", "bailando", "diff"), 3, True),
        ("FACT BAS true - shifted, rescaled", lambda r, s: _g(s, "beats", "bas", "fact", "diff"), 3, True),
        ("FACT BAS true - shifted, bars rescaled", lambda r, s: _g(s, "bars", "bas", "fact", "diff"), 3, True),
        ("annotated span / motion length ((end - start) / frames)", lambda r, s: _g(s, "span", "scale"), 4, False),
        ("phase locking R, default beats", lambda r, s: r["default"]["locking"]["R"], 3, False),
        ("phase locking R, tuned beats", lambda r, s: r["tuned"]["locking"]["R"], 3, False),
        ("phase locking R, thirds (mean of 3)",
         lambda r, s: np.mean([t["R"] for t in r["tuned"]["locking_thirds"]]), 3, False),
        ("largest best-phase jump between thirds (beats)", lambda r, s: r["tuned"]["thirds_phase_spread"], 2, False),
        ("phase locking R, half-beats", lambda r, s: r["tuned"]["locking_half_beat"]["R"], 3, False),
        ("phase locking R, bars", lambda r, s: r["bars"]["locking"]["R"], 3, False),
        ("phase locking R, lag-corrected beats", lambda r, s: _g(r, "corrected", "locking", "R"), 3, False),
        ("phase locking R, beats rescaled", lambda r, s: _g(s, "beats", "locking", "R"), 3, False),
        ("phase locking R, bars rescaled", lambda r, s: _g(s, "bars", "locking", "R"), 3, False),
        ("phase locking R, bars stretched to the annotated span",
         lambda r, s: _g(s, "span", "bars", "locking", "R"), 3, False),
        ("motion's dominant frequency / music's (at its beat multiple)",
         lambda r, s: r["tempo"]["motion_over_music"], 4, False),
        ("per-dance best time scale", lambda r, s: r["tempo"]["grid_best_scale"], 4, False),
        ("best lag (s)", lambda r, s: r["lag"]["lag_s"], 2, True),
    ]
    cols = list(groups)
    lines = ["| measure | " + " | ".join(f"{c} (n={len(groups[c])})" for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for label, fn, dig, signed in metrics:
        cells = [fmt_mse([fn(results[n], rescaled.get(n)) for n in groups[c]], dig, signed) for c in cols]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def significance_rows(results: dict, rescaled: dict, groups: dict) -> list[str]:
    tests = [
        ("beats, tuned: Rayleigh p < 0.05", lambda r, s: r["tuned"]["locking"]["p"]),
        ("beats, default: Rayleigh p < 0.05", lambda r, s: r["default"]["locking"]["p"]),
        ("half-beats: Rayleigh p < 0.05", lambda r, s: r["tuned"]["locking_half_beat"]["p"]),
        ("bars: Rayleigh p < 0.05", lambda r, s: r["bars"]["locking"]["p"]),
        ("bars rescaled: Rayleigh p < 0.05", lambda r, s: _g(s, "bars", "locking", "p")),
        ("bars stretched to the annotated span: Rayleigh p < 0.05",
         lambda r, s: _g(s, "span", "bars", "locking", "p")),
        ("beats rescaled: Rayleigh p < 0.05", lambda r, s: _g(s, "beats", "locking", "p")),
        ("lag search: block-shuffle p < 0.05", lambda r, s: r["lag"]["p"]),
        ("FACT BAS default beats: shifted-beat p < 0.05", lambda r, s: r["default"]["bas"]["fact"]["p"]),
        ("Bailando BAS default beats: shifted-beat p < 0.05", lambda r, s: r["default"]["bas"]["bailando"]["p"]),
        ("FACT BAS tuned beats: shifted-beat p < 0.05", lambda r, s: r["tuned"]["bas"]["fact"]["p"]),
        ("Bailando BAS tuned beats: shifted-beat p < 0.05", lambda r, s: r["tuned"]["bas"]["bailando"]["p"]),
        ("FACT BAS bars: shifted-bar p < 0.05", lambda r, s: _g(r, "bars", "bas", "fact", "p")),
        ("FACT BAS lag-corrected: shifted-beat p < 0.05", lambda r, s: _g(r, "corrected", "bas", "fact", "p")),
    ]
    cols = list(groups)
    lines = ["| test (dances passing; binomial p of that count when 5 % pass by chance) | "
             + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for label, fn in tests:
        cells = []
        for c in cols:
            ps = [fn(results[n], rescaled.get(n)) for n in groups[c]]
            ps = [p for p in ps if p is not None and np.isfinite(p)]
            k = sum(p < 0.05 for p in ps)
            cells.append(f"{k}/{len(ps)} (p={binom_tail(k, len(ps)):.2g})" if ps else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None) -> int:
    from core.data.dance_melody import dance_folders
    from core.paths import data_root

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(data_root() / "dance" / "dance_with_melody"))
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "data"))
    ap.add_argument("--draws", type=int, default=32, help="random beat shifts per dance for the BAS baseline")
    ap.add_argument("--null", type=int, default=50, help="block shuffles per dance for the lag search's null")
    ap.add_argument("--only", nargs="*", help="folder names to check (default: all with a song)")
    args = ap.parse_args(argv)

    folders = [f for f in dance_folders(args.root) if (f / "audio.mp3").is_file() and (f / "config.json").is_file()]
    if args.only:
        folders = [f for f in folders if f.name in set(args.only)]
    if not folders:
        print(f"no dance with a song under {args.root}", file=sys.stderr)
        return 1
    t0 = time.time()
    results: dict = {}
    # One worker: the machine's two cores are shared with a training run.
    with mp.get_context("spawn").Pool(1) as pool:
        for name, res in pool.imap(_check_one, [(str(f), args.draws, args.null) for f in folders]):
            results[name] = res
            print(f"{name}: {time.time() - t0:.0f} s", flush=True)

        names = list(results)
        groups = {"all": names}
        for st in STYLE_ORDER:
            sel = [n for n in names if results[n]["style"] == st]
            if sel:
                groups[st] = sel
        scale_fits = {g: pooled_scale(results, groups[g], "grid_z") for g in groups if len(groups[g]) >= 3}
        bar_fits = {g: pooled_scale(results, groups[g], "bar_z") for g in groups if len(groups[g]) >= 3}
        # The waltzes are the only dances whose minima lock to the music's grid: their bar fit sets the scale.
        scale = (bar_fits["waltz"] if "waltz" in bar_fits else scale_fits["all"])["scale"]
        jobs = [(str(f), results[f.name]["_arrays"]["tuned_song"], results[f.name]["_arrays"]["bars_song"], scale,
                 args.draws) for f in folders]
        rescaled = dict(pool.imap(_rescale_one, jobs))
    elapsed = time.time() - t0

    control = wrong_song_control(results, groups)
    for r in results.values():
        r.pop("_arrays")
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_reports(out_dir, results, rescaled, groups, scale_fits, bar_fits, scale, control, elapsed, args)
    print(f"wrote {out_dir / 'dance_pairs.md'} and {out_dir / 'dance_pairs.json'} ({elapsed:.0f} s)")
    return 0


def write_reports(out_dir: Path, results, rescaled, groups, scale_fits, bar_fits, scale, control, elapsed,
                  args) -> None:
    lag_phase = {g: circ_stats([results[n]["lag"]["lag_over_period"] for n in groups[g]]) for g in groups}
    bar_phase = {g: circ_stats([results[n]["bars"]["locking"]["phase"] for n in groups[g]]) for g in groups}
    bar_phase_rs = {g: circ_stats([_g(rescaled.get(n), "bars", "locking", "phase") for n in groups[g]])
                    for g in groups}
    lags = np.array([results[n]["lag"]["lag_s"] for n in results])
    recommended = {}
    for n, r in results.items():
        recommended[n] = {"style": r["style"], "offset_s_given": r["offset_s_given"], "lag_s": r["lag"]["lag_s"],
                          "lag_p": r["lag"]["p"], "recommended_offset_s": r["offset_s_given"],
                          "recommended_time_scale": scale,
                          "recommended_source_fps": 25.0 / scale,
                          "annotated_span_scale": _g(rescaled.get(n), "span", "scale", default=None)}
    payload = {
        "command": "python scripts/check_dance_pairs.py " + " ".join(sys.argv[1:]),
        "settings": {"kinematic_sigma_frames": 2.0, "shift_draws": args.draws, "lag_null_shuffles": args.null,
                     "max_lag_s": 2.0, "lag_grid_hz": 62.5},
        "seconds": elapsed,
        "time_scale_fit_grid": scale_fits, "time_scale_fit_bars": bar_fits,
        "lag_phase_clustering": lag_phase, "bar_phase_clustering": bar_phase,
        "bar_phase_clustering_rescaled": bar_phase_rs, "wrong_song_control": control,
        "lag_s_quartiles": np.quantile(lags, [0.25, 0.5, 0.75]).tolist(),
        "recommended": recommended,
        "dances": results, "rescaled": rescaled,
    }
    from core.io.plain_json import json_safe
    (out_dir / "dance_pairs.json").write_text(json.dumps(json_safe(payload, finite=True, digits=6), indent=1) + "\n")

    md = [
        "# Dance-with-Melody: are music and motion aligned?",
        "",
        f"`python scripts/check_dance_pairs.py` on the {len(results)} dances that have a song "
        f"(`core/data/pair_check.py`; {elapsed:.0f} s with one worker on a 2-core CPU machine). Every number below "
        "is in `dance_pairs.json`.",
        "",
        "Definitions. Kinematic beats: strict minima of the mean joint speed, Gaussian-smoothed with sigma 2 frames "
        "(30 fps, the loader's rigid clip). Default beats: the app's own beats without a style "
        "(`core.features.beats.beat_times`, the tempo lock's), tracked over the whole song and cut to the "
        "dance's span (song time = `start_position / 25` + motion time). Tuned beats: the app's beats at the "
        "dance's style's level (`beat_times(style=...)`, the beats the training pairs carry; the styles' "
        "strict-tempo ranges in `core.features.style_tempo`: waltz 84-90, cha-cha 120-128, rumba 100-108, "
        "tango 124-132 BPM, dancesport rules' bars per minute times beats per bar). Bars: every 3rd (waltz) or 4th tuned beat, the phase chosen by the bass (20-200 Hz) onset strength. "
        f"BAS margin: BAS with the true beats minus the mean over {args.draws} copies shifted by a random fraction "
        "of a beat; z = margin / std of the shifted copies, p = the copies' share above the true score (a "
        "motion stopping exactly on every beat gets z ~ 1.2 and the smallest p, 1/(draws + 1)). R: mean resultant "
        "length of the minima's phase in the beat (bar) interval, Rayleigh p. Lag: the lag within +-2 s (62.5 Hz grid) maximising the correlation "
        "of the onset envelope with a train of 50 ms Gaussians at the kinematic beats; p against "
        f"{args.null} copies of the motion's beats shuffled in 2 s blocks. Time scale: song time = offset + scale "
        "x motion time; the scale maximises the Rayleigh Z (n R^2) of the minima within the grid of the motion's "
        "own period (the nearest 1-8 beats; a lag only rotates the phases, so the scale is found without it).",
        "",
        "## Summary (mean ± standard error over dances)",
        "",
        *summary_rows(results, rescaled, groups),
        "",
        "## Significance",
        "",
        *significance_rows(results, rescaled, groups),
        "",
        "Across-dance clustering (do the dances share one phase? Rayleigh over dances):",
        "",
        "| phase | " + " | ".join(groups) + " |",
        "|---|" + "---|" * len(groups),
        "| best lag, fraction of a beat | " + " | ".join(
            f"R {lag_phase[g]['R']:.2f}, p {lag_phase[g]['p']:.2g}" for g in groups) + " |",
        "| minima's bar phase | " + " | ".join(
            f"R {bar_phase[g]['R']:.2f} at {bar_phase[g]['phase']:.2f}, p {bar_phase[g]['p']:.2g}"
            for g in groups) + " |",
        "| minima's bar phase, rescaled | " + " | ".join(
            f"R {bar_phase_rs[g]['R']:.2f} at {bar_phase_rs[g]['phase']:.2f}, p {bar_phase_rs[g]['p']:.2g}"
            for g in groups) + " |",
        "",
        "Control: each dance's minima against the bars of the next dance of its style (a song of the same style "
        "it was not danced to, at that dance's offset):",
        "",
        "| style | mean R bar, own song | mean R bar, other song | p < 0.05, own / other | phase clustering over "
        "dances, own / other song |",
        "|---|---|---|---|---|",
        *[f"| {g} | {np.mean([results[n]['bars']['locking']['R'] for n in groups[g]]):.3f} | {c['R_mean']:.3f} | "
          f"{sum(results[n]['bars']['locking']['p'] < 0.05 for n in groups[g])}/{len(groups[g])} / "
          f"{c['n_p_below_0_05']}/{len(groups[g])} | R {bar_phase[g]['R']:.2f} (p {bar_phase[g]['p']:.2g}) / "
          f"R {c['phase_clustering']['R']:.2f} (p {c['phase_clustering']['p']:.2g}) |" for g, c in control.items()],
        "",
        "Tempo following: the motion's dominant frequency against the music's at the same beat multiple, own song "
        "against the other song (Pearson r over the dances; median |log ratio|, 0.01 = 1 %):",
        "",
        "| style | r own | r other | median abs log ratio own | other |",
        "|---|---|---|---|---|",
        *[f"| {g} | {c['tempo_following']['r_own']:.2f} | {c['tempo_following']['r_other']:.2f} | "
          f"{c['tempo_following']['median_abs_log_ratio_own']:.4f} | "
          f"{c['tempo_following']['median_abs_log_ratio_other']:.4f} |" for g, c in control.items()],
        "",
        f"Best lags over all dances: quartiles {np.quantile(lags, 0.25):+.2f} / {np.quantile(lags, 0.5):+.2f} / "
        f"{np.quantile(lags, 0.75):+.2f} s (a uniform spread over +-2 s would give -1 / 0 / +1).",
        "",
        "Time scale (pooled Rayleigh Z over the dances; bootstrap over dances for the standard error):",
        "",
        "| group | grid of the motion's period: scale ± se (95 % CI), Z sum at 1 -> at best | bars: scale ± se "
        "(95 % CI), Z sum at 1 -> at best |",
        "|---|---|---|",
        *[f"| {g} (n={scale_fits[g]['n']}) | {scale_fits[g]['scale']:.4f} ± {scale_fits[g]['se']:.4f} "
          f"({scale_fits[g]['ci95'][0]:.4f}-{scale_fits[g]['ci95'][1]:.4f}), "
          f"{scale_fits[g]['z_sum_at_1']:.0f} -> {scale_fits[g]['z_sum_at_best']:.0f} | "
          f"{bar_fits[g]['scale']:.4f} ± {bar_fits[g]['se']:.4f} ({bar_fits[g]['ci95'][0]:.4f}-"
          f"{bar_fits[g]['ci95'][1]:.4f}), {bar_fits[g]['z_sum_at_1']:.0f} -> {bar_fits[g]['z_sum_at_best']:.0f} |"
          for g in scale_fits],
        "",
        f"\"rescaled\" columns use the waltzes' pooled bar-grid scale, {scale:.4f} (song time = offset + "
        f"{scale:.4f} x motion time, i.e. the motion's 25 fps read as {25 / scale:.2f} fps).",
        "",
        "## Per dance",
        "",
        "R and p with the tuned beats; BAS margins with the default beats (z against the shifted copies); "
        "motion/music: the motion's dominant frequency over the music's at the nearest beat multiple; best scale: "
        "the dance's own time-scale fit.",
        "",
        *per_dance_table(results, rescaled),
        "",
    ]
    findings = out_dir / "dance_pairs_findings.md"
    if findings.is_file():
        md += ["## Findings", "", findings.read_text().strip(), ""]
    (out_dir / "dance_pairs.md").write_text("\n".join(md))


if __name__ == "__main__":
    os.environ.setdefault("MOFUSION_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
