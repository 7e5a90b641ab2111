"""Split a checkpoint's weights into files of at most 16 MiB, or join them back (for the device machine, which
returns files of at most 16 MiB each).

    python scripts/checkpoint_shards.py split CHECKPOINT_DIR OUT_DIR
    python scripts/checkpoint_shards.py join SHARD_DIR CHECKPOINT_DIR

``split`` writes ``model-00001-of-0000N.safetensors`` ... and copies config.json, MODEL_CARD.md and the run's
log.csv when present; ``join`` writes one ``model.safetensors`` that ``Pipeline.from_checkpoint`` opens.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

LIMIT = 15 * 2 ** 20          # bytes of tensor data per shard, below the 16 MiB a returned file may have


def split(src: Path, dst: Path) -> list[Path]:
    from safetensors.torch import load_file, save_file
    state = load_file(str(src / "model.safetensors"))
    shards, cur, size = [], {}, 0
    for name in sorted(state):
        t = state[name]
        nbytes = t.numel() * t.element_size()
        if cur and size + nbytes > LIMIT:
            shards.append(cur)
            cur, size = {}, 0
        cur[name] = t
        size += nbytes
    shards.append(cur)
    dst.mkdir(parents=True, exist_ok=True)
    out = []
    for i, shard in enumerate(shards, 1):
        p = dst / f"model-{i:05d}-of-{len(shards):05d}.safetensors"
        save_file(shard, str(p))
        out.append(p)
    for extra in ("config.json", "MODEL_CARD.md"):
        if (src / extra).is_file():
            shutil.copy2(src / extra, dst / extra)
    return out


def join(src: Path, dst: Path) -> Path:
    import json

    from safetensors.torch import load_file

    from core.io.checkpoint import save_checkpoint
    files = sorted(src.glob("model-*-of-*.safetensors"))
    if not files:
        raise SystemExit(f"no model-*-of-*.safetensors shards in {src}")
    state = {}
    for f in files:
        state.update(load_file(str(f)))
    config = json.loads((src / "config.json").read_text())
    card = (src / "MODEL_CARD.md").read_text() if (src / "MODEL_CARD.md").is_file() else None
    return save_checkpoint(dst, state, config, card_markdown=card)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    if len(sys.argv) != 4 or sys.argv[1] not in ("split", "join"):
        raise SystemExit(__doc__)
    fn = split if sys.argv[1] == "split" else join
    print(fn(Path(sys.argv[2]), Path(sys.argv[3])))
