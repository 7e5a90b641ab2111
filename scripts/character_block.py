"""Write a checkpoint's ``character`` block (core.character): its training dances' median bone lengths.

    python scripts/character_block.py [--checkpoint assets/demo_model] [--data-root ../shared/data]

The trainer writes the block into every checkpoint it makes; this script adds it to one made before it had one
(the bundled demo model), from the same training split (the checkpoint's data card names it) that the trainer
would have used. It changes nothing else in ``config.json``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.character import Character  # noqa: E402
from core.data.dance_corpus import build_dance_corpus  # noqa: E402
from core.paths import data_root  # noqa: E402
from core.skeleton import Skeleton  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "assets" / "demo_model"))
    ap.add_argument("--data-root", default=None, help="the shared data folder (default $MOFUSION_DATA or ../shared/data)")
    args = ap.parse_args(argv)
    path = Path(args.checkpoint) / "config.json"
    config = json.loads(path.read_text())
    card = config.get("data_card") or {}
    train = {d["name"] for d in card.get("dances", []) if d.get("split") == "train"}
    test = sorted(d["name"] for d in card.get("dances", []) if d.get("split") == "eval")
    if not train:
        print(f"{path}: the data card names no training dances", file=sys.stderr)
        return 2
    corpus = build_dance_corpus(args.data_root or data_root(), fps=float(config["fps"]), test=test,
                                cache_dir=ROOT / ".cache" / "corpus")
    positions = [ex.positions for ex in corpus.examples if ex.clip_name in train]
    block = Character.config_block(positions, Skeleton.from_dict(config["skeleton"]).parents)
    block["source"] = f"the median over the {len(positions)} training dances of the data card"
    config["character"] = block
    path.write_text(json.dumps(config, indent=2) + "\n")
    print(f"{path}: character bones {block['bone_lengths']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
