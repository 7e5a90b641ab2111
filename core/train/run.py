"""From a training config to a trained checkpoint: build the data for the config's kind, then run the loop."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from core.data.dataset import MotionMusicDataset, PairedExample, collate, fit_normalizer
from core.paths import data_root
from core.train.config import ConfigError, TrainConfig
from core.train.trainer import Trainer, TrainingData


def _demo_examples(cfg: TrainConfig, out: Path):
    from core.data.corpus import build_demo_corpus
    root = Path(cfg.data.root) if cfg.data.root else data_root()
    corpus = build_demo_corpus(root, fps=cfg.data.fps, holdout_song=cfg.data.holdout_song or "metal_madness",
                               seed=cfg.run.seed, cache_dir=cfg.data.cache_dir or out / "cache")
    return corpus.train, corpus.card(), corpus.card_markdown()


def _dance_examples(cfg: TrainConfig, out: Path):
    from core.data.dance_corpus import TEST_DANCES, build_dance_corpus, style_tempi
    root = Path(cfg.data.root) if cfg.data.root else data_root()
    corpus = build_dance_corpus(root, fps=cfg.data.fps, test=tuple(cfg.data.test_dances or TEST_DANCES),
                                mocap=cfg.data.mocap, seed=cfg.run.seed, cache_dir=cfg.data.cache_dir or out / "cache")
    card = corpus.card()
    card["style_tempo"] = style_tempi(corpus.train)      # reference tempi of tempo-locked generation
    examples, markdown = corpus.train, corpus.card_markdown()
    if cfg.data.motion_sources:
        from core.data.motion_corpus import styled_motion_examples
        extra, info = styled_motion_examples(root, cfg.data.motion_sources, fps=cfg.data.fps,
                                             cache_dir=cfg.data.cache_dir or out / "cache")
        examples = examples + extra
        card["motion_sources"] = info
        # each motion style joins the style menu under its first caption; it has no tempo (no music was heard
        # with it), so a prompt naming it is a prompt, and the tempo lock reads the song at the styles' middle
        card["prompts"] = {**card.get("prompts", {}), **{i["style"]: i["captions"][0] for i in info.values()}}
        markdown += "\n" + "\n".join(f"- {s}: {i['clips']} clips, {i['minutes']} min of motion without music, "
                                      f"captioned {i['captions'][0]!r}" for s, i in info.items()) + "\n"
    return examples, card, markdown


def _motion_examples(cfg: TrainConfig, out: Path):
    from core.data.corpus_cards import motion_card_markdown
    from core.data.motion_corpus import SOURCE_IDS, build_motion_corpus
    root = Path(cfg.data.root) if cfg.data.root else data_root()
    corpus = build_motion_corpus(root, fps=cfg.data.fps, sources=tuple(cfg.data.sources or SOURCE_IDS),
                                 cache_dir=cfg.data.cache_dir or out / "cache")
    return corpus.train, corpus.card(), motion_card_markdown(corpus.info)


def _aistpp_examples(cfg: TrainConfig, out: Path):
    from core.data.aistpp import AISTPPDataset
    from core.features.audio import load_audio, log_mel
    if not cfg.data.root:
        raise ConfigError("data.root must point at the AIST++ folder (with motions/, splits/ and music/)")
    ds = AISTPPDataset(cfg.data.root, music_dir=cfg.data.music_dir)
    mels: dict[str, np.ndarray] = {}
    examples = []
    for name in ds.split("train"):
        clip = ds.load(name, fps=cfg.data.fps)
        song = clip.music
        if song not in mels:
            audio = load_audio(song)
            mels[song] = log_mel(audio.samples, audio.sr)
        examples.append(PairedExample(positions=clip.positions, texts=clip.texts, clip_name=clip.name,
                                      song_id=Path(song).stem, mel=mels[song], fps=cfg.data.fps))
    card = {"dataset": "AIST++", "root": str(cfg.data.root), "train_sequences": len(examples),
            "songs": len(mels), "hours": sum(e.duration for e in examples) / 3600}
    return examples, card, f"# AIST++ training data\n\n{len(examples)} sequences, {len(mels)} songs.\n"


def _humanml3d_examples(cfg: TrainConfig, out: Path):
    from core.data.humanml3d import HumanML3DDataset
    if not cfg.data.root:
        raise ConfigError("data.root must point at the HumanML3D folder (with new_joints/, texts/ and split files)")
    ds = HumanML3DDataset(cfg.data.root)
    examples = []
    for mid in ds.split("train"):
        for clip in ds.load_subclips(mid, fps=cfg.data.fps, min_frames=cfg.data.window):
            examples.append(PairedExample(positions=clip.positions, texts=clip.texts, clip_name=clip.name,
                                          fps=cfg.data.fps))
    card = {"dataset": "HumanML3D", "root": str(cfg.data.root), "train_clips": len(examples),
            "hours": sum(e.duration for e in examples) / 3600}
    return examples, card, f"# HumanML3D training data\n\n{len(examples)} captioned clips.\n"


def _collate(batch, text_encoder, music: bool) -> dict:
    out = collate(batch, text_encoder=text_encoder)
    if not music:            # a model without music conditioning must not be handed mel frames
        out.pop("music")
        out.pop("rhythm", None)
    return out


_KINDS = {"dance": _dance_examples, "demo": _demo_examples, "motion": _motion_examples, "aistpp": _aistpp_examples,
          "humanml3d": _humanml3d_examples}


def build_training_data(cfg: TrainConfig, out: Path, examples: list[PairedExample] | None = None,
                        card: dict | None = None, card_markdown: str = "", text_encoder=None) -> TrainingData:
    """The dataset for ``cfg.data.kind`` (or the given ``examples``), its normaliser and its card."""
    if examples is None and cfg.data.kind == "packed":
        from core.data.packed_corpus import read_packed_corpus
        if not cfg.data.root:
            raise ConfigError("data.root must name the packed corpus file (scripts/pack_corpus.py writes one)")
        examples, card, card_markdown, packed_encoder = read_packed_corpus(cfg.data.root)
        text_encoder = text_encoder or packed_encoder
    elif examples is None:
        try:
            build = _KINDS[cfg.data.kind]
        except KeyError:
            raise ConfigError(f"unknown data kind {cfg.data.kind!r}; choose {', '.join(_KINDS)} or packed") from None
        examples, card, card_markdown = build(cfg, out)
    diffusion = cfg.objective == "diffusion"       # the in-betweener reads neither music nor text
    has_music = diffusion and any(e.has_music for e in examples) and cfg.model.get("music_dim", 80) != 0
    has_text = diffusion and any(e.texts for e in examples) and cfg.model.get("text_dim", 384) != 0
    normalizer = fit_normalizer(examples, window=cfg.data.window, include_mirror=cfg.data.mirror_p > 0,
                                root_scale=cfg.data.root_scale, joint_scale=cfg.data.joint_scale)
    dataset = MotionMusicDataset(examples, window=cfg.data.window, rng_seed=cfg.run.seed, mirror_p=cfg.data.mirror_p,
                                 samples_per_epoch=max(len(examples), cfg.optim.batch_size * 50),
                                 motion_fps=cfg.data.fps, tempo_p=cfg.data.tempo_p,
                                 tempo_range=tuple(cfg.data.tempo_range), sampling=cfg.data.sampling,
                                 style_balance=cfg.data.style_balance, balance_by=cfg.data.balance_by,
                                 tempo_without_music=cfg.data.tempo_without_music, rotate_p=cfg.data.rotate_p,
                                 body_p=cfg.data.body_p, body_range=tuple(cfg.data.body_range),
                                 part_jitter=cfg.data.part_jitter,
                                 rhythm=has_music and bool(cfg.model.get("rhythm_dim", 0)))
    if has_text and text_encoder is None:
        from core.features.text import make_text_encoder
        text_encoder = make_text_encoder(cfg.text_encoder)
    return TrainingData(dataset=dataset, collate=functools.partial(_collate, text_encoder=text_encoder if has_text else None,
                                                                   music=has_music),
                        normalizer=normalizer, card=card or {}, card_markdown=card_markdown,
                        has_music=has_music, has_text=has_text)


def train_from_config(cfg: TrainConfig, out: str | Path, progress: bool = True, steps: int | None = None) -> dict:
    out = Path(out)
    data = build_training_data(cfg, out)
    if cfg.objective == "inbetween":
        from core.train.inbetween_trainer import InbetweenTrainer
        return InbetweenTrainer(cfg, out, data).run(steps=steps, progress=progress)
    return Trainer(cfg, out, data).run(steps=steps, progress=progress)
