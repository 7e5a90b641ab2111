"""The evaluation report: ``report.md`` (one table per metric family), PNG plots and ``results.json``.

Everything is drawn from the results dict of :mod:`core.evaluation.suite`, so a report can be rewritten
from a saved ``results.json`` alone. Plots use matplotlib's Agg canvas directly (no pyplot, no GUI backend).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from core.io.atomic import atomic_write

PLOTS = {"bas_per_song": "bas_per_song.png", "attention": "attention_on_beats.png",
         "inbetween": "inbetween_vs_spacing.png"}



def _plausible_cell(ph: dict, who: str) -> str:
    p = (ph.get("plausible") or {}).get(who)
    return "-" if p is None else f"{p['implausible']} of {p['of']}"

def _f(x, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    v = float(x)
    if abs(v) < 0.5 * 10 ** -digits:
        return f"{0.0:.{digits}f}"              # no "-0.000"
    if abs(v) >= 1e5:
        return f"{v:.{digits}g}"
    return f"{v:.{digits}f}"


def _table(headers, rows) -> list[str]:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


# --- plots ---------------------------------------------------------------------------------------------
def _figure(width=6.4, height=3.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png")
    return path


def plot_bas_per_song(results: dict, path: Path) -> Path | None:
    per_song = results["metrics"]["beat_alignment"].get("per_song") or {}
    if not per_song:
        return None
    songs = sorted(per_song)
    series = [("fact_ground_truth", "FACT, ground truth"), ("fact_model", "FACT, model"),
              ("bailando_ground_truth", "Bailando, ground truth"), ("bailando_model", "Bailando, model")]
    fig = _figure(min(10.0, max(6.4, 0.9 * len(songs) + 2)), 4.4)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(songs))
    w = 0.8 / len(series)
    for k, (key, label) in enumerate(series):
        vals = [per_song[s].get(key) for s in songs]
        ax.bar(x + (k - 1.5) * w, [np.nan if v is None else v for v in vals], w, label=label)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{s} (n={per_song[s].get('n', 0)})" for s in songs], fontsize=8,
                       rotation=25 if len(songs) > 4 else 0, ha="right" if len(songs) > 4 else "center")
    ax.set_ylabel("BAS (sigma = 3 frames)")
    ax.set_ylim(0, 1)
    ax.set_title("Beat Alignment Score per song")
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def plot_attention(results: dict, path: Path) -> Path | None:
    curve = results["metrics"]["attention"].get("curve") or {}
    offsets = curve.get("offsets_s")
    levels = [k for k in curve if k not in ("offsets_s", "normalisation")]
    if not offsets or not levels:
        return None
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for lvl in levels:
        y = [np.nan if v is None else v for v in curve[lvl]]
        ax.plot(offsets, y, label=lvl, lw=2.2 if lvl in ("mid", "all") else 1.0,
                ls="--" if lvl == "all" else "-")
    ax.axvline(0.0, color="k", lw=0.6)
    ax.axhline(1.0, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("audio frame offset from the nearest beat (s)")
    ax.set_ylabel("mean attention / its mean")
    ax.set_title("Music cross-attention around beats (last denoising step)")
    ax.legend(fontsize=7, ncol=4)
    return _save(fig, path)


def plot_inbetween(results: dict, path: Path) -> Path | None:
    ib = results["metrics"]["inbetweening"]
    spacings = [s for s in ib.get("spacings", []) if ib.get(f"every_{s}", {}).get("linear_cm") is not None]
    if not spacings:
        return None
    fig = _figure(5.2, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    for key, label, style in (("linear_cm", "linear interpolation", "o--"), ("model_cm", "model", "o-")):
        y = [ib[f"every_{s}"][key] for s in spacings]
        ax.plot(spacings, [np.nan if v is None else v for v in y], style, label=label)
    ax.set_xticks(spacings)
    ax.set_xlabel("keyframe spacing (frames)")
    ax.set_ylabel("mean joint error on generated frames (cm)")
    ax.set_title("In-betweening error vs keyframe spacing")
    ax.legend(fontsize=8)
    return _save(fig, path)


# --- markdown ------------------------------------------------------------------------------------------
def _header(r: dict) -> list[str]:
    run, s = r["run"], r["settings"]
    lines = ["# MoFusion evaluation report", ""]
    if r["mode"] == "checkpoint":
        lines += [f"- checkpoint: `{run['checkpoint']}` (sha256 `{run['checkpoint_sha256']}`)",
                  f"- data: `{run['split']}`, {run['n_items']} motions ({min(run['frames'])}-{max(run['frames'])} "
                  f"frames at {run['fps']:g} fps, skeleton {run['skeleton']}); reference set: {run['reference']} "
                  f"({run['n_reference']} motions)",
                  f"- sampling: {s['sampler']}, {s['steps']} steps, eta {s['eta']}, music guidance {s['guidance']}, "
                  f"pins enforced by {s['enforcement']}{', rigid bones' if s.get('rigid') else ''}; seeds {run['seeds'][0]}..{run['seeds'][-1]} "
                  f"({run['seed_rule']})",
                  f"- multimodality: {s['mm_samples']} samples for each of the first {s['mm_inputs']} inputs "
                  "(the paper uses 50)"]
    else:
        lines += [f"- generated motions: `{run['generated']}` ({run['n_items']} files; checkpoint named in them: "
                  f"{run['checkpoint'] or 'none'})",
                  f"- reference: {run['reference'] or 'none (the generated set is its own reference)'} "
                  f"({run['n_reference']} motions); beats: {run['beats']}"]
    lines += [f"- {run['started']}, {run['seconds']:.1f} s in all ({run['seconds_generation']:.1f} s generating); "
              f"python {run['python']}, torch {run['torch']}, numpy {run['numpy']}, torch threads: {run['threads']}"
              + (f", device {run['device']}" if "device" in run else ""), ""]
    return lines


def _checks(r: dict) -> list[str]:
    rows = []
    for c in r["checks"]:
        verdict = "not run" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
        rows.append([c["name"], c["rule"], _numbers(c["numbers"]), f"**{verdict}**"])
    return ["## Quality checks", ""] + _table(["check", "rule", "numbers", "result"], rows)


def _numbers(d: dict, prefix: str = "") -> str:
    parts = []
    for k, v in d.items():
        if isinstance(v, dict):
            parts.append(_numbers(v, f"{prefix}{k}."))
        else:
            parts.append(f"{prefix}{k} {_f(v)}")
    return ", ".join(parts)


def _sections(r: dict, plots: dict) -> list[str]:
    m, skipped = r["metrics"], r.get("skipped", {})
    gt_name = "ground truth" if r["mode"] == "checkpoint" else "reference set"
    out: list[str] = []

    def skip_note(fam):
        return [f"_Not computed: {skipped[fam]}._", ""] if fam in skipped else []

    ba = m["beat_alignment"]
    out += ["## Beat alignment (BAS, sigma = 3 frames)", "",
            "FACT's definition (AIST++/FACT `calculate_beat_scores.py`) averages over the **motion** beats of the "
            "unsmoothed speed; Bailando's averages over the **music** beats, motion beats taken from the speed "
            f"smoothed by a Gaussian of sigma 5 frames. The {gt_name} column is the real motion on its paired "
            "music. Paper (AIST++, eq. 10 after FACT): ground truth 0.237, MoFusion 0.253.", ""]
    out += skip_note("beat_alignment")
    out += _table(["definition", gt_name, "model"],
                  [["FACT (over motion beats)", _f(ba["fact"]["ground_truth"]), _f(ba["fact"]["model"])],
                   ["Bailando (over music beats)", _f(ba["bailando"]["ground_truth"]), _f(ba["bailando"]["model"])]])
    if ba.get("per_song"):
        out += _table(["song", "n", f"FACT {gt_name}", "FACT model", f"Bailando {gt_name}", "Bailando model"],
                      [[s, v.get("n", 0), _f(v.get("fact_ground_truth")), _f(v.get("fact_model")),
                        _f(v.get("bailando_ground_truth")), _f(v.get("bailando_model"))]
                       for s, v in sorted(ba["per_song"].items())])
    if plots.get("bas_per_song"):
        out += [f"![BAS per song]({plots['bas_per_song'].name})", ""]

    fid, div = m["fid"], m["diversity"]
    out += ["## FID and diversity", "",
            "Kinetic (k, 72/66-d) and geometric (g, 32-d) features, both sets z-scored by the reference set "
            "(Bailando's `quantized_metrics`). The ground-truth FID compares the real motions with the reference "
            "set: 0 by construction when the reference is those same motions. FID needs many more motions than "
            "feature dimensions to be stable; with few, compare models on the same set only.", ""]
    out += skip_note("fid")
    out += _table(["metric", gt_name, "model"],
                  [["FID_k", _f(fid["fid_k"]["ground_truth"]), _f(fid["fid_k"]["model"])],
                   ["FID_g", _f(fid["fid_g"]["ground_truth"]), _f(fid["fid_g"]["model"])],
                   ["Div_k", _f(div["div_k"]["ground_truth"]), _f(div["div_k"]["model"])],
                   ["Div_g", _f(div["div_g"]["ground_truth"]), _f(div["div_g"]["model"])]])

    mm = m["multimodality"]
    out += ["## Multimodality", "",
            f"Mean distance between the samples generated for the same input ({mm['pairs']}), on features "
            "z-scored by the reference set; averaged over inputs.", ""]
    out += skip_note("multimodality")
    out += _table(["metric", "inputs", "samples per input", "model"],
                  [["MM_k", mm["n_inputs"], _f(mm["samples_per_input"]), _f(mm["mm_k"]["model"])],
                   ["MM_g", mm["n_inputs"], _f(mm["samples_per_input"]), _f(mm["mm_g"]["model"])]])

    ph = m["physical"]
    out += ["## Physical plausibility", "",
            "PFC: EDGE's physical foot contact score (lower is better). Foot skating: fraction of frame "
            "transitions in which a foot within 5 cm of the floor (y = 0) moves faster than 0.5 m/s (GMD). Bone "
            "std: per-bone standard deviation of the length across frames. Symmetry: mean |left - right| bone "
            "length.", ""]
    out += _table(["metric", gt_name, "model"],
                  [["PFC", _f(ph["pfc"]["ground_truth"]), _f(ph["pfc"]["model"])],
                   ["foot skating ratio", _f(ph["foot_skating_ratio"]["ground_truth"]),
                    _f(ph["foot_skating_ratio"]["model"])],
                   ["bone std, mean over bones (cm)", _f(ph["bone_std_cm_mean"]["ground_truth"]),
                    _f(ph["bone_std_cm_mean"]["model"])],
                   ["bone std, worst bone (cm, mean over dances)", _f(ph["bone_std_cm_max_bone"]["ground_truth"]),
                    _f(ph["bone_std_cm_max_bone"]["model"])],
                   ["bone std, worst bone of any dance (cm)", _f(ph["bone_std_cm_worst"]["ground_truth"]),
                    _f(ph["bone_std_cm_worst"]["model"])],
                   ["L/R symmetry error (cm)", _f(ph["symmetry_cm"]["ground_truth"]), _f(ph["symmetry_cm"]["model"])],
                   ["rig fit error, mean (cm): what a BVH of the motion loses",
                    _f(ph.get("rig_fit_error_cm", {}).get("ground_truth")),
                    _f(ph.get("rig_fit_error_cm", {}).get("model"))],
                   ["a person's motion (core.plausibility): dances judged implausible",
                    _plausible_cell(ph, "ground_truth"), _plausible_cell(ph, "model")]])
    out += [f"Worst judged model dance: {ph['plausible']['model']['worst']}", ""] if "plausible" in ph else []

    ib = m["inbetweening"]
    out += ["## In-betweening", "",
            "Whole poses pinned every k frames (from frame 0, plus the last frame); the model generates the "
            "rest with the true music. Mean per-joint position error on the generated frames, against linear "
            "interpolation of the same keyframes.", ""]
    out += skip_note("inbetweening")
    out += _table(["keyframes every", "motions", "linear interpolation (cm)", "model (cm)"],
                  [[f"{s} frames", ib.get(f"every_{s}", {}).get("n", 0), _f(ib.get(f"every_{s}", {}).get("linear_cm")),
                    _f(ib.get(f"every_{s}", {}).get("model_cm"))] for s in ib["spacings"]])
    if plots.get("inbetween"):
        out += [f"![In-betweening error vs spacing]({plots['inbetween'].name})", ""]

    fc = m["forecasting"]
    out += ["## Forecasting", "",
            f"The first {fc['seed_frames']} frames pinned, the rest generated. Error: mean per-joint position error "
            "on the forecast frames, against the zero-velocity baseline (the last seed pose held). Seam speed: the "
            "fastest joint's speed into the first generated frame, against the 99th percentile of the real "
            "held-out motion's frame-to-frame speeds.", ""]
    out += skip_note("forecasting")
    out += _table(["metric", "baseline / real", "model"],
                  [["forecast error (cm)", f"zero velocity {_f(fc['zero_velocity_cm'])}", _f(fc["model_cm"])],
                   ["seam speed, mean (m/s)", f"real motion at that frame {_f(fc['ground_truth_seam_speed_mps'])}",
                    _f(fc["seam_speed_mps"])],
                   ["seam speed, worst forecast (m/s)",
                    f"real p95 {_f(fc['real_p95_mps'])}, p99 {_f(fc['real_p99_mps'])}",
                    _f(fc["seam_speed_max_mps"])],
                   ["forecasts within their own clip's p99", "–", _f(fc["fraction_within_clip_p99"])]])

    mu = m["music_use"]
    shuffle = (mu.get("shuffle") or {}).get("description", "–")
    out += ["## Music use", "",
            f"Each dance is generated twice with the same seed: for its true music and for the same music shuffled "
            f"in time ({shuffle}); both are scored against the **true** beats. The {gt_name} columns score the "
            "real motion against the true beats and against where the beats went in the shuffled music (chance "
            "level).", ""]
    out += skip_note("music_use")
    out += _table(["BAS", f"{gt_name}, true beats", f"{gt_name}, shuffled beats", "model, true music",
                   "model, shuffled music"],
                  [[name, _f(mu[d]["ground_truth_true"]), _f(mu[d]["ground_truth_shuffled"]), _f(mu[d]["true"]),
                    _f(mu[d]["shuffled"])] for d, name in (("bas_fact", "FACT"), ("bas_bailando", "Bailando"))])

    at = m["attention"]
    out += ["## Attention on beats", "",
            f"Music cross-attention of the conditional pass at the last denoising step (batch item 0): the share "
            f"of the attention mass on audio frames within ±{at['window_s']:g} s of a beat, against the share "
            "uniform attention would put there. Ratio > 1: the attention concentrates on beats (the paper finds "
            "the sharpest peaks at the bottleneck, 'mid').", ""]
    out += skip_note("attention")
    if at["levels"]:
        out += _table(["level", "mass near beats", "uniform share", "ratio"],
                      [[lvl, _f(v["fraction"]), _f(v["uniform_fraction"]), _f(v["ratio"], 2)]
                       for lvl, v in at["levels"].items()])
    if plots.get("attention"):
        out += [f"![Attention on beats]({plots['attention'].name})", ""]
    return out


def render_markdown(results: dict, plots: dict | None = None) -> str:
    plots = plots or {}
    lines = _header(results) + _checks(results) + _sections(results, plots)
    lines += ["All numbers, per motion and with every setting, are in `results.json`.", ""]
    return "\n".join(lines)


def write_report(results: dict, out_dir) -> dict:
    """Write ``report.md``, ``results.json`` and the PNG plots to ``out_dir``; returns ``{name: path}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for key, fn in (("bas_per_song", plot_bas_per_song), ("attention", plot_attention),
                    ("inbetween", plot_inbetween)):
        p = fn(results, out / PLOTS[key])
        if p is not None:
            written[key] = p
    with atomic_write(out / "results.json", "w", encoding="utf-8") as f:
        json.dump(results, f, indent=2, allow_nan=False)
    written["results"] = out / "results.json"
    with atomic_write(out / "report.md", "w", encoding="utf-8") as f:
        f.write(render_markdown(results, written))
    written["report"] = out / "report.md"
    return written
