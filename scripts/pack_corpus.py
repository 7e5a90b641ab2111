"""Pack a training config's corpus into one small file for a machine without the data (scripts/device_train.sh).

    python scripts/pack_corpus.py [--config configs/demo.json] [--out .device/corpus.npz]

Builds the config's training examples here (``../shared/data``, the text encoder), encodes every caption, and
writes them with ``core.data.packed_corpus``; prints the file's size (the device machine takes a working tree of
64 MiB in all, the repository included).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.data.packed_corpus import write_packed_corpus  # noqa: E402
from core.features.text import make_text_encoder  # noqa: E402
from core.train.config import TrainConfig  # noqa: E402
from core.train.run import _KINDS  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "demo.json"))
    ap.add_argument("--out", default=str(ROOT / ".device" / "corpus.npz"))
    args = ap.parse_args(argv)
    cfg = TrainConfig.load(args.config)
    cfg.data.cache_dir = cfg.data.cache_dir or str(ROOT / ".cache" / "corpus")
    examples, card, card_md = _KINDS[cfg.data.kind](cfg, ROOT / ".cache")
    path = write_packed_corpus(args.out, examples, card, card_md, make_text_encoder(cfg.text_encoder))
    size = path.stat().st_size
    print(f"{path}: {len(examples)} examples, {size / 2**20:.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
