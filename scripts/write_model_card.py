"""Write assets/demo_model/MODEL_CARD.md from what was measured: the checkpoint's config (training facts, data
card) and the quality report's results.json. Run after bench/quality.py:

    python scripts/write_model_card.py [--checkpoint assets/demo_model] [--results bench/reports/quality/results.json]
        [--stage "configs/demo.json:STEPS:what it did"] ...

Each ``--stage`` is one training run, in order, each started from the previous one's weights (``run.init_from``);
without any, the checkpoint's own training facts make the one stage.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.io.checkpoint import CheckpointConfig, load_checkpoint, save_checkpoint  # noqa: E402

OPTIONS = {
    "prediction": "the network predicts the clean motion M0 and the noise is derived from it (the paper predicts "
                  "the noise; measured: `bench/reports/ab/`)",
    "pin_input": "the pins (known values and their mask) are an input of the network",
    "pin_interp": "so is their linear interpolation over time, a dense first guess between keyframes",
    "music_locality": "a learnable per-head penalty on the time between a motion frame and a music frame",
    "music_band_s": "music keys farther than this many seconds from a motion frame are hidden (banded attention)",
    "pin_base": "the estimate of the clean motion is the pins' interpolation (cubic Hermite: Catmull-Rom tangents) "
                "plus the network's correction, whose last layer started at zero (the Delta-interpolator's idea)",
    "rhythm_dim": "rhythm channels on the motion's frame grid beside x_t (`core/features/rhythm.py`: beat and bar "
                  "phase, local tempo, a beat pulse, onset strength, 13 MFCC, 12 chroma), dropped with the music",
}


def _fmt(v, nd=3):
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x, nd)}" if not isinstance(x, dict) else f"{k}: ({_fmt(x, nd)})"
                         for k, x in v.items() if not isinstance(x, list))
    return "-" if v is None else str(v)


def _checks_table(results: dict) -> list[str]:
    lines = ["| check | bar | result | numbers |", "|---|---|---|---|"]
    for c in results.get("checks", []):
        verdict = {True: "PASS", False: "FAIL", None: "reported"}[c.get("passed")]
        lines.append(f"| {c['name']} | {c['rule']} | **{verdict}** | {_fmt(c.get('numbers'))} |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(ROOT / "assets" / "demo_model"))
    ap.add_argument("--results", default=str(ROOT / "bench" / "reports" / "quality" / "results.json"))
    ap.add_argument("--stage", action="append", default=[], metavar="CONFIG:STEPS:WHAT")
    ap.add_argument("--note", action="append", default=[], help="a line for the Limits section (repeat)")
    ap.add_argument("--loss-plot", action="append", default=[], metavar="PNG",
                    help="a loss-curve picture of some of the stages (repeat; default docs/demo_model_loss.png)")
    args = ap.parse_args()
    args.loss_plot = args.loss_plot or ["docs/demo_model_loss.png"]
    state, config, _ = load_checkpoint(args.checkpoint)
    conditioning = CheckpointConfig.from_dict(config)
    results = json.loads(Path(args.results).read_text())
    tr, data = config.get("training", {}), config.get("data_card", {})
    m = config["model"]
    stages = []
    for st in args.stage:
        cfg, steps, what = (st.split(":", 2) + ["", ""])[:3]
        stages.append((cfg, int(steps), what))
    if not stages:
        stages = [("configs/demo.json", int(tr.get("steps", 0)), "the whole run")]
    total = sum(n for _, n, _ in stages)
    opts = [f"`{k}` = {m[k]!r}: {OPTIONS[k]}" for k in OPTIONS if m.get(k)]
    lines = [
        "# MoFusion Studio demo model", "",
        "A MoFusion 1D U-Net (cross-modal transformer blocks; music and text condition one model together) "
        "trained by this project, on a 2-core CPU, on real ballroom dances motion-captured to their music. It is "
        "small and short-trained; the checks below say what it can and cannot do. For real work, train "
        "`configs/aistpp.json` on AIST++ on a GPU.", "",
        "## Model", "",
        f"- {tr.get('parameters', 0) / 1e6:.2f} M parameters; U-Net widths "
        f"{[m['base_channels'] * k for k in m['channel_mults']]}, kernel {m['kernel_size']}, {m['n_heads']} heads, "
        f"context {m['context_dim']}",
        *[f"- {o}" for o in opts],
        f"- skeleton {config['skeleton']['name']} ({len(config['skeleton']['joint_names'])} joints), {config['fps']} fps, "
        f"training window {conditioning.window} frames",
        "- music: log-Mel 80 bands at 16 kHz, hop 512; text: all-MiniLM-L6-v2 token embeddings",
        f"- style prompts (the app's style menu): {', '.join(repr(v) for v in conditioning.prompts.values())}",
        f"- noise schedule: {config['schedule']}", "",
        "## Training", "",
        f"With the project's own command, {len(stages)} stage(s), each from the previous one's EMA weights:",
        *[f"{i}. `mofusion train --config {cfg}`: {n} steps{': ' + what if what else ''}" for i, (cfg, n, what) in
          enumerate(stages, 1)],
        "",
        f"- last stage: batch {tr.get('batch_size')}, lr {tr.get('lr')}, EMA {tr.get('ema_decay')}, "
        f"{tr.get('precision', 'fp32')}, {tr.get('seconds', 0) / 3600:.1f} h on {tr.get('device')} ({tr.get('host')}, "
        f"torch {tr.get('torch')}), seed {tr.get('seed')}",
        f"- total: {total} steps of batch {tr.get('batch_size')}; all of it on a CPU",
        f"- the loss curves: {', '.join(f'`{p}`' for p in args.loss_plot)} (`scripts/plot_training_stages.py`); to "
        "go on training from these weights: `mofusion train --config configs/demo_continue.json`", "",
        "## Data", "",
    ]
    if data.get("kind") == "dance":
        src = data["sources"][0]
        lines += [f"- **{src['what']}** ({data['pairs']['minutes_paired']:.1f} minutes of paired dance).",
                  f"  License: **{src['license']}** (`assets/licenses/dance_with_melody.NOTICE.md`). Cite: {src['citation']}.",
                  "  None of its audio or motion is in this repository or the wheel.",
                  "- per style (pairs for training / held out / dances without a song, minutes): " + "; ".join(
                      f"{k} {v['pairs_train']}/{v['pairs_test']}/{v['text_only']}, {v['minutes']:.1f} min"
                      for k, v in sorted(data["per_style"].items())),
                  f"- test split, by song, never trained on: {', '.join(data['split']['test'])}",
                  f"- processing: {data['processing']}",
                  "- each dance's text is its style (\"a waltz\", \"a cha-cha\", ...); 30 % of training crops drop it "
                  "(and 10 % the music), so the model also dances from the music alone"]
        mo = data.get("mocap", {})
        if mo.get("mode") != "none":
            lines.append(f"- other real mocap as text-only examples ({mo.get('mode')}): {mo.get('examples')} examples, "
                         f"{mo.get('hours', 0) * 60:.1f} min (DeepMimic clips, five climbing sequences; licenses in "
                         f"`assets/licenses/`); `{mo.get('held_out_source')}` (CMU subject 01) is left out of training "
                         "to test in-betweening on motion of a kind the model never saw")
        lines.append("- the pairs were checked before training (`docs/data/dance_pairs.md`): the dancers' speed "
                     "minima do not lock to the beats with any tracker; waltzes lock to the bar")
    lines += ["", "## Measured quality (`bench/quality.py` on the test songs)", ""]
    lines += _checks_table(results)
    run = results.get("run", {})
    lines += ["", f"Settings: `{json.dumps(run.get('settings'))}`; {run.get('samples')} dances generated in "
                  f"{run.get('seconds', 0):.0f} s on {run.get('machine')}.",
              "The full report with every metric: `bench/reports/quality/report.md`.", "", "## Limits", ""]
    lines += [f"- {n}" for n in args.note]
    lines += ["- Trained on 40 minutes of four ballroom styles (26 of the 37 pairs are waltzes, one a tango): other "
              "music gets a ballroom dance; a tango prompt has a single real tango behind it.",
              "- Beat alignment: the real dances' speed minima do not sit on the beats either, so BAS cannot show "
              "music use here; the tempo and style checks do.", ""]
    card = "\n".join(lines)
    save_checkpoint(args.checkpoint, state, config, card_markdown=card)
    print(card)
    return 0


if __name__ == "__main__":
    sys.exit(main())
