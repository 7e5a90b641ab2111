"""The data cards of the training corpora as Markdown, drawn from a corpus's ``info`` alone: the demo corpus
(:mod:`core.data.corpus`), the real music-dance pairs (:mod:`core.data.dance_corpus`, ``info["kind"] == "dance"``)
and the motion of every source (:mod:`core.data.motion_corpus`, ``"motion"``).
"""
from __future__ import annotations


def card_markdown(info: dict) -> str:
    """The card of the corpus whose ``info`` (its JSON data card) this is."""
    cards = {"dance": dance_card_markdown, "motion": motion_card_markdown}
    return cards.get(info.get("kind"), demo_card_markdown)(info)


def demo_card_markdown(c: dict) -> str:
    lines = ["# Demo training corpus", "", "## Sources", "",
             "| source | what | license | license file |", "|---|---|---|---|"]
    for s in c["sources"]:
        lines.append(f"| {s['id']} | {s['what']} | {s['license']} | {s['license_file'] or '-'} |")
    m = c["motion"]
    lines += ["", "## Motion", "",
              f"- {m['n_clips']} clips, {m['hours_source']:.3f} h of source motion at {c['fps']} fps "
              f"({m['hours_source'] * 60:.1f} min, before mirroring and tiling)",
              f"- paired examples: {m['hours_paired']:.3f} h; text-only examples: {m['hours_text_only']:.3f} h "
              "(both including mirrored copies)"]
    p = c["pairs"]
    lines += ["", "## Pairs and split", "",
              f"- {p['train']} training pairs, {p['eval']} held-out pairs; "
              f"{p['text_only_train']} + {p['text_only_eval']} text-only examples (train + eval)",
              f"- held-out song: `{c['split']['holdout_song']}` (all its pairings are eval)",
              f"- held-out clips: {', '.join('`' + h + '`' for h in c['split']['holdout_clips'])}",
              "- pairings per music source: " + ", ".join(f"{k} {v}" for k, v in sorted(p['per_music'].items()))]
    lines += ["", "## Pairing method", "", c["pairing"]["method"]]
    b = c["bas"]
    lines += ["", "## Beat Alignment Score (sigma = 3 frames, mean over pairs)", "",
              "| | warped | unwarped, same music span |", "|---|---|---|",
              f"| FACT (over motion beats, unsmoothed) | {b['warped_fact']:.3f} | {b['unwarped_fact']:.3f} |",
              f"| Bailando (over music beats, smoothed) | {b['warped_bailando']:.3f} | {b['unwarped_bailando']:.3f} |",
              "", f"Mean fraction of motion beats matched: {b['match_fraction']:.3f} over {b['n_pairs']} pairs."]
    if c.get("skipped"):
        lines += ["", "## Left out", ""] + [f"- {s}" for s in c["skipped"]]
    lines += ["", f"Built in {c['build_seconds']:.1f} s" + (" (from cache)" if c.get("from_cache") else "") + "."]
    return "\n".join(lines) + "\n"


def dance_card_markdown(c: dict) -> str:
    s = c["sources"][0]
    lines = ["# Training corpus: real music-dance pairs", "",
             f"**{s['what']}.** License: {s['license']} (`{s['license_file']}`). Cite: {s['citation']}.", "",
             "None of its audio or motion is in the repository or the wheel; only statistics derived from it.", "",
             "| style | pairs (train) | pairs (test) | dances without song | minutes |", "|---|---|---|---|---|"]
    for style, v in sorted(c["per_style"].items()):
        lines.append(f"| {style} | {v['pairs_train']} | {v['pairs_test']} | {v['text_only']} | {v['minutes']:.1f} |")
    lines += ["", f"Test split (by song, never trained on): {', '.join(c['split']['test'])}.",
              f"Processing: {c['processing']}.", ""]
    m = c["mocap"]
    if m.get("mode") != "none":
        lines.append(f"Other mocap ({m['mode']}): {m['examples']} examples, {m['hours'] * 60:.1f} min, from "
                     f"{len(m['clips'])} clips; `{m['held_out_source']}` is left out of training entirely.")
    if c.get("skipped"):
        lines += ["", "Left out:"] + [f"- {x}" for x in c["skipped"]]
    return "\n".join(lines) + "\n"


def motion_card_markdown(c: dict) -> str:
    lines = ["# Training corpus: the motion of every source", "",
             "Motion only (no audio is read). The Dance-with-Melody motion has no license: none of it is in the "
             "repository or the wheel; only statistics derived from it.", "",
             "| source | clips (train) | minutes (train) | held out | minutes (held out) | height m | leg m |",
             "|---|---|---|---|---|---|---|"]
    for name, v in c["sources"].items():
        h, leg = v.get("height_m", ["-", "-"]), v.get("leg_m", ["-", "-"])
        lines.append(f"| {name} | {len(v['train_clips'])} | {v['train_minutes']:.1f} | {', '.join(v['eval_clips'])} | "
                     f"{v['eval_minutes']:.1f} | {h[0]}-{h[1]} | {leg[0]}-{leg[1]} |")
    lines += ["", f"Split: {c['rule']}."]
    if c.get("skipped"):
        lines += ["", "Left out:"] + [f"- {k}: {v}" for k, v in c["skipped"].items()]
    return "\n".join(lines) + "\n"
