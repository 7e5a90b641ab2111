"""A training corpus packed into one small file, for a machine that has neither the data nor the text encoder.

A GPU lent for minutes has no network and none of ``../shared/data``; it gets this file instead
(``scripts/pack_corpus.py`` writes it, ``data.kind: "packed"`` reads it). It holds the training examples
exactly as the dataset reads them (positions, mel, beats, rhythm tracks, captions and styles), the data card,
and every caption's token embeddings, so no text encoder is needed there. Sizes are kept small without
losing what matters: the root's path in float32, the root-relative joints (within a metre or two, so float16
keeps them to a fraction of a millimetre), the mel and rhythm tracks in float16, all compressed.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from core.data.dataset import PairedExample

VERSION = 1


class PackedCorpusError(ValueError):
    """A packed corpus that cannot be written or read."""


class PackedTextEncoder:
    """``encode(texts) -> (emb (B, L, D), mask (B, L))`` from a table of precomputed token embeddings; a caption
    that is not in the table is refused by name."""

    def __init__(self, table: dict[str, np.ndarray]):
        self.table = table

    def encode(self, texts):
        rows = []
        for t in texts:
            if t not in self.table:
                raise PackedCorpusError(f"the packed corpus holds no embedding of the caption {t!r}")
            rows.append(self.table[t])
        lt = max(r.shape[0] for r in rows)
        dim = rows[0].shape[1]
        emb = torch.zeros(len(rows), lt, dim)
        mask = torch.zeros(len(rows), lt, dtype=torch.bool)
        for i, r in enumerate(rows):
            emb[i, :r.shape[0]] = torch.from_numpy(r.astype(np.float32))
            mask[i, :r.shape[0]] = True
        return emb, mask


def write_packed_corpus(path, examples: list[PairedExample], card: dict, card_markdown: str, text_encoder) -> Path:
    """Pack ``examples`` (with their captions encoded by ``text_encoder``) into ``path`` (.npz)."""
    path = Path(path)
    texts = sorted({t for e in examples for t in e.texts if t})
    table_emb, table_len = [], []
    for i in range(0, len(texts), 32):
        emb, mask = text_encoder.encode(texts[i:i + 32])
        emb, mask = np.asarray(emb, np.float32), np.asarray(mask, bool)
        for row, m in zip(emb, mask, strict=True):
            table_emb.append(row[m])
            table_len.append(int(m.sum()))
    meta = [{"texts": e.texts, "clip_name": e.clip_name, "song_id": e.song_id,
             "music_start_seconds": e.music_start_seconds, "mirrored": e.mirrored, "warp_stats": e.warp_stats,
             "fps": e.fps, "loopable": e.loopable, "split": e.split, "n_frames": e.n_frames,
             "n_mel": 0 if e.mel is None else int(e.mel.shape[0]), "n_beats": int(e.music_beats_in_span.size),
             "n_rhythm": 0 if e.rhythm is None else int(e.rhythm.shape[0])} for e in examples]
    pos = np.concatenate([e.positions for e in examples]).astype(np.float32)
    mels = [e.mel for e in examples if e.mel is not None]
    rhythms = [e.rhythm for e in examples if e.rhythm is not None]
    header = {"version": VERSION, "examples": meta, "card": card, "card_markdown": card_markdown, "texts": texts}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, header=np.array(json.dumps(header)), root=pos[:, 0],
        relative=(pos[:, 1:] - pos[:, :1]).astype(np.float16),
        mel=np.concatenate(mels).astype(np.float16) if mels else np.zeros((0, 80), np.float16),
        beats=np.concatenate([e.music_beats_in_span for e in examples]),
        rhythm=np.concatenate(rhythms).astype(np.float16) if rhythms else np.zeros((0, 1), np.float16),
        text_emb=np.concatenate(table_emb).astype(np.float16) if table_emb else np.zeros((0, 384), np.float16),
        text_len=np.array(table_len, np.int64))
    return path


def read_packed_corpus(path) -> tuple[list[PairedExample], dict, str, PackedTextEncoder]:
    """``(examples, card, card_markdown, text encoder)`` from a file :func:`write_packed_corpus` wrote."""
    path = Path(path)
    if not path.is_file():
        raise PackedCorpusError(f"no packed corpus at {path} (scripts/pack_corpus.py writes one)")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in ("root", "relative", "mel", "beats", "rhythm", "text_emb", "text_len")}
    except (OSError, ValueError, KeyError) as exc:
        raise PackedCorpusError(f"the packed corpus {path} is unreadable ({exc})") from None
    if header.get("version") != VERSION:
        raise PackedCorpusError(f"{path} is a packed corpus of version {header.get('version')}, this reads {VERSION}")
    pos = np.concatenate([arrays["root"][:, None], arrays["root"][:, None] + arrays["relative"].astype(np.float32)],
                         axis=1)
    examples = []
    ip = im = ib = ir = 0
    for m in header["examples"]:
        n, nm, nb, nr = m.pop("n_frames"), m.pop("n_mel"), m.pop("n_beats"), m.pop("n_rhythm")
        examples.append(PairedExample(
            positions=pos[ip:ip + n], mel=arrays["mel"][im:im + nm].astype(np.float32) if nm else None,
            music_beats_in_span=arrays["beats"][ib:ib + nb],
            rhythm=arrays["rhythm"][ir:ir + nr].astype(np.float32) if nr else None, **m))
        ip, im, ib, ir = ip + n, im + nm, ib + nb, ir + nr
    table, k = {}, 0
    for text, length in zip(header["texts"], arrays["text_len"], strict=False):
        table[text] = arrays["text_emb"][k:k + int(length)]
        k += int(length)
    return examples, header["card"], header["card_markdown"], PackedTextEncoder(table)
