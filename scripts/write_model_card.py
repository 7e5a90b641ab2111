"""Write assets/demo_model/MODEL_CARD.md from what was measured: the checkpoint's config (training facts, data
card) and the quality report's results.json. Run after bench/quality.py:

    python scripts/write_model_card.py --stage configs/demo.json:2000 --stage configs/demo_stage2.json:6000 \
        [--stage configs/demo_stage3.json:N] [--checkpoint assets/demo_model] [--results bench/reports/quality/results.json]

Each ``--stage CONFIG:STEPS`` is one training run, in order, each started from the previous one's weights; the
checkpoint's own training facts are the last stage's.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from core.io.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402

WHAT = {
    "configs/demo.json": "its first version, with `noise_path` off and per-channel normalisation",
    "configs/demo_stage2.json": "the same model with the per-channel noise path switched on (it starts silent, so "
                                "the model continues where the previous stage ended)",
    "configs/demo_stage3.json": "the root's horizontal channels normalised by 0.7 m instead of their std (2.8 m), "
                                "so the error every channel keeps after denoising is 4x fewer centimetres of root "
                                "jitter (`data.root_scale`)",
    "configs/demo_stage4.json": "every root-relative channel normalised by one scale, 0.1 m, instead of its own "
                                "std (0.03-0.29 m), so every joint gets the same error budget in metres "
                                "(`data.joint_scale`)",
    "configs/demo_stage5.json": "the bone-length loss L_s weighted 10x (`loss.lambda_s`; the paper's eq. 4 leaves "
                                "it unweighted, and in square metres it is tiny next to L_da)",
    "configs/demo_stage6.json": "the pins (known values and their mask) given to the network as input "
                                "(`model.pin_input`, a zero-initialised layer, so the stage starts exactly where the "
                                "last ended) and half the training crops given random editor-like pins: keyframes, "
                                "seed frames, sparse poses, joint and root tracks (`loss.p_pins`); without pins the "
                                "model is the music/text model it was",
    "configs/demo_stage7.json": "two layers more: `model.music_locality` (a learnable per-head penalty on the time "
                                "between a motion frame and a music frame in the cross-attention) and "
                                "`model.noise_wide_taps` 31 (a wide high-pass filter on the noise path, for the "
                                "root's jittery horizontal path; it learned only a small share and did not "
                                "measurably reduce the root's single-step error)",
}


def _music_margin(results: dict) -> list[str]:
    """A music check that passes by a hair is not evidence of music use: the per-dance differences and their
    standard error say whether the margin stands out from the noise."""
    import numpy as np
    items = results.get("metrics", {}).get("music_use", {}).get("per_item", [])
    out = []
    for key, name in (("bas_fact", "FACT"), ("bas_bailando", "Bailando")):
        try:
            d = np.array([it[key]["true"] - it[key]["shuffled"] for it in items], float)
            g = np.array([it[key]["ground_truth_true"] - it[key]["ground_truth_shuffled"] for it in items], float)
        except (TypeError, KeyError):
            return []
        if len(d) < 2:
            return []
        out.append(f"{name} {d.mean():+.4f} +- {d.std(ddof=1) / np.sqrt(len(d)):.4f} (real dances {g.mean():+.3f})")
    return [f"- Music use, BAS true minus shuffled music over {len(items)} dances (mean +- standard error): "
            + "; ".join(out) + ". Unless the model's margin is several standard errors above zero, the music "
            "check's verdict is noise: this model shows no real music use yet."]


def _fmt(v, nd=3):
    return "-" if v is None else (f"{v:.{nd}f}" if isinstance(v, float) else str(v))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(ROOT / "assets" / "demo_model"))
    ap.add_argument("--results", default=str(ROOT / "bench" / "reports" / "quality" / "results.json"))
    ap.add_argument("--stage", action="append", required=True, metavar="CONFIG:STEPS",
                    help="one training stage, in order (repeat)")
    args = ap.parse_args()
    stages = []
    for st in args.stage:
        cfg, _, steps = st.rpartition(":")
        stages.append((cfg, int(steps)))
    total = sum(n for _, n in stages)
    state, config, _ = load_checkpoint(args.checkpoint)
    results = json.loads(Path(args.results).read_text())
    tr, data = config.get("training", {}), config.get("data_card", {})
    m = config["model"]
    lines = [
        "# MoFusion Studio demo model", "",
        "A MoFusion 1D U-Net (cross-modal transformer blocks, music + text conditioning) trained by this project "
        "on the small real dataset that ships beside it. It exists so the app works out of the box; it is **not** "
        "a model trained on AIST++ or HumanML3D, and the numbers below show how far it is from one.", "",
        "## Model", "",
        f"- {tr.get('parameters', 0) / 1e6:.2f} M parameters; U-Net widths "
        f"{[m['base_channels'] * k for k in m['channel_mults']]}, kernel {m['kernel_size']}, {m['n_heads']} heads, "
        f"context {m['context_dim']}; eps_skip={m.get('eps_skip')}, noise_path={m.get('noise_path')}, "
        f"pin_input={m.get('pin_input', False)}",
        f"- skeleton {config['skeleton']['name']} ({len(config['skeleton']['joint_names'])} joints), {config['fps']} fps, "
        f"training window {config['conditioning'].get('window')} frames",
        "- music: log-Mel 80 bands at 16 kHz, hop 512; text: all-MiniLM-L6-v2 token embeddings",
        f"- noise schedule: {config['schedule']}", "",
        "## Training", "",
        f"The weights were trained in {len(stages)} stages on this machine's CPU, with the project's own command, "
        "each stage from the previous stage's EMA weights (`run.init_from`):",
        *[f"{i}. `mofusion train --config {cfg}`: {n} steps, {WHAT.get(cfg, '')}" for i, (cfg, n) in
          enumerate(stages, 1)],
        "`configs/demo.json` holds the final configuration (architecture, normalisation, losses); a fresh run of it "
        "trains that in one stage.", "",
        f"- last stage: {tr.get('steps')} steps, batch {tr.get('batch_size')}, lr {tr.get('lr')}, EMA {tr.get('ema_decay')}, "
        f"{tr.get('precision', 'fp32')}, {tr.get('seconds', 0) / 60:.0f} min on {tr.get('device')} ({tr.get('host')}, "
        f"torch {tr.get('torch')}), seed {tr.get('seed')}",
        f"- total: {total} steps of batch {tr.get('batch_size')} on a shared 2-core CPU; no GPU was lent to "
        "these sessions", "",
    ]
    lines += ["## Data", ""]
    if data:
        mo, pairs = data.get("motion", {}), data.get("pairs", {})
        lines += [f"- {mo.get('n_clips')} real motion clips, {mo.get('hours_source', 0) * 60:.1f} min of source motion "
                  "(DeepMimic reference motions incl. both dances, CMU subject 01, five climbing sequences)",
                  "- music: the four Sectoid songs and 17 CC0 Sonic Pi loops; the mocap has no music, so each clip was "
                  "paired with music by beat-synchronous time warping (see the data card in config.json)",
                  f"- held out: the song {data.get('split', {}).get('holdout_song', 'metal_madness')!r} and the clips "
                  f"{', '.join(data.get('split', {}).get('holdout_clips', []))}",
                  f"- pairs: {pairs.get('train')} training and {pairs.get('eval')} held-out music-motion pairs, plus "
                  f"{pairs.get('text_only_train')} text-only training examples (mirrored copies included)",
                  f"- Beat Alignment Score of the pairs (FACT definition), warped {data.get('bas', {}).get('warped_fact', 0):.3f} "
                  f"vs the same clips unwarped on the same music {data.get('bas', {}).get('unwarped_fact', 0):.3f}"]
    lines += ["- licenses: DeepMimic clips zlib (pybullet), CMU mocap free for research and commercial use, holosoma "
              "Apache-2.0, Sectoid songs MIT, Sonic Pi loops CC0 (texts in `assets/licenses/`)", "",
              "## Measured quality (held-out data, `bench/quality.py`)", ""]
    lines += ["| check | rule | result | numbers |", "|---|---|---|---|"]
    for c in results.get("checks", []):
        verdict = {True: "PASS", False: "FAIL", None: "not run"}[c.get("passed")]
        lines.append(f"| {c['name']} | {c['rule']} | **{verdict}** | `{json.dumps(c.get('numbers'))[:240]}` |")
    s = results.get("settings", {})
    lines += ["", f"Settings: {json.dumps(s)[:400]}", "",
              "The full report with every metric: `bench/reports/quality/report.md`.", "",
              "## Limits", "",
              "- Trained for a few thousand steps on under three minutes of real motion; diffusion models of this "
              "kind are trained for hundreds of thousands of steps on hours of motion. Expect jitter, bone-length "
              "drift and weak use of the music; the checks above say by how much.",
              *_music_margin(results),
              "- What would fix it: train longer (a GPU run of `configs/demo.json` for 100k+ steps), and more real "
              "dance data (AIST++ via `configs/aistpp.json`).", ""]
    card = "\n".join(lines)
    save_checkpoint(args.checkpoint, state, config, card_markdown=card)
    print(card)
    return 0


if __name__ == "__main__":
    sys.exit(main())
