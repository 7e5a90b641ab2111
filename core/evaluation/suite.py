"""`mofusion eval`: generate with a checkpoint (or read generated files) and measure everything.

Two modes. :func:`evaluate_checkpoint` takes a checkpoint and a dataset split, generates each item's dance
itself (sampler settings and seeds from :class:`EvalSettings`; item ``i`` uses seed ``seed + i`` for all its
generations) and measures: BAS in both definitions (FACT: over motion beats, unsmoothed; Bailando: over
music beats, smoothed), FID_k/FID_g against a reference set and Div_k/Div_g, multimodality (K samples per
input), PFC, foot skating, bone-length consistency and left/right symmetry, in-betweening (keyframes every 15
and every 30 frames, against linear interpolation of the same keyframes), forecasting (40 seed frames,
against the zero-velocity baseline, and the seam speed against the real motion's 99th percentile), music use
(BAS of the dance for the true music against the same music shuffled in time) and attention on beats
(:func:`core.metrics.attention_beat_mass` of the captured music cross-attention, per U-Net level, at the last
step). :func:`evaluate_folder` measures a folder of generated ``.npz`` files against a reference.

Items (:class:`EvalItem`) come from a *split spec* or a folder (:mod:`.item_sources`). They are cut to their
first ``max_frames`` frames and recentred (root x = z = 0 on frame 0, as the training crops; no metric depends
on it). Every number lands in one JSON-ready dict; ``core.evaluation.report`` writes it out with tables and plots.

This module runs an evaluation; its parts, each importable from here too:

- :mod:`.items`: :class:`EvalItem`, one motion with its music; :mod:`.item_sources`: where items come from;
- :mod:`.settings`: :class:`EvalSettings`; :mod:`.music_shuffle`: the music out of time, for the music-use test;
- :mod:`.metric_families`: the metrics, family by family; :mod:`.checks`: the pass/fail quality checks;
- :mod:`.errors`: :class:`EvaluationError`.
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from core.evaluation.checks import BONE_STD_LIMIT_CM, MUSIC_MARGIN_SE, quality_checks
from core.evaluation.errors import EvaluationError
from core.evaluation.item_sources import (
    aistpp_items,
    corpus_items,
    default_cache_dir,
    demo_items,
    load_items,
    npz_items,
)
from core.evaluation.items import EvalItem, mel_frame_shift, spread
from core.evaluation.metric_families import FAMILIES, keyframe_frames, measure, measure_folder, transition_speeds
from core.evaluation.music_shuffle import SHUFFLES, shuffle_music
from core.evaluation.settings import EvalSettings
from core.io.plain_json import json_safe
from core.skeleton import Skeleton

__all__ = ["BONE_STD_LIMIT_CM", "FAMILIES", "MUSIC_MARGIN_SE", "SHUFFLES", "EvalItem", "EvalSettings",
           "EvaluationError", "aistpp_items", "checkpoint_sha256", "corpus_items", "default_cache_dir", "demo_items",
           "evaluate_checkpoint", "evaluate_folder", "keyframe_frames", "load_items", "mel_frame_shift", "npz_items",
           "quality_checks", "shuffle_music", "spread", "transition_speeds"]


def checkpoint_sha256(path) -> str | None:
    """SHA-256 of a checkpoint's weights and config (folder or ``.safetensors`` file)."""
    from core.io.checkpoint import _resolve

    weights, config, _ = _resolve(path)
    h = hashlib.sha256()
    for f in (weights, config):
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def _versions() -> dict:
    import platform

    import scipy
    import torch
    return {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "threads": torch.get_num_threads(), "machine": platform.machine()}


def _finish(results: dict) -> dict:
    """The results with their checks, as plain JSON; NaN/inf become None (the JSON is written with allow_nan=False)."""
    results["checks"] = quality_checks(results)
    return json_safe(results, finite=True, what="the evaluation results")


def _prepare(items, settings: EvalSettings, max_frames: int, skeleton: Skeleton | None) -> list[EvalItem]:
    out = []
    for it in items:
        if skeleton is not None and tuple(it.skeleton.joint_names) != tuple(skeleton.joint_names):
            raise EvaluationError(f"{it.name} is on skeleton {it.skeleton.name!r} ({it.skeleton.n_joints} joints) "
                                  f"but the model's is {skeleton.name!r} ({skeleton.n_joints} joints)")
        if it.n_frames < settings.min_frames:
            continue
        out.append(it.cropped(max_frames).recentred())
    if settings.max_items is not None:
        out = spread(out, settings.max_items)
    if not out:
        raise EvaluationError(f"no motion has at least {settings.min_frames} frames to evaluate")
    return out


def _corpus_kw(config: dict) -> dict:
    """The demo-corpus parameters the checkpoint was trained with (its ``data_card``), so that ``demo:eval``
    is exactly its held-out data; the corpus defaults where the card is absent."""
    card = config.get("data_card") or {}
    split, pairing = card.get("split") or {}, card.get("pairing") or {}
    kw = {}
    if split.get("holdout_song"):
        kw["holdout_song"] = split["holdout_song"]
    if split.get("holdout_clips"):
        kw["holdout_clips"] = tuple(split["holdout_clips"])
    for key in ("min_rate", "max_rate", "max_skip", "song_pairings", "loop_pairings", "clip_seconds", "seed"):
        if key in pairing:
            kw[key] = pairing[key]
    if card.get("fps"):
        kw["fps"] = card["fps"]
    return kw


def _log(log, text):
    if log is not None:
        log(text)


# --- checkpoint mode ---------------------------------------------------------------------------------------
def _sample(pipe, n_frames, mel, settings: EvalSettings, seed: int, candidates: int = 1, constraint=None,
            capture: bool = False, beats=None):
    """``(positions (K, N, J, 3), AttentionCapture of the last step or None)``: a request through
    ``Pipeline.request`` (the app's and the CLI's path), its music the item's mel window (``beats`` on its
    clock, for a model that reads the rhythm)."""
    from core.pipeline import MusicCondition

    music = None
    if mel is not None:
        music = MusicCondition(mel=mel, beats=np.zeros(0) if beats is None else beats,
                               duration=int(n_frames) / pipe.fps)
    request = pipe.request(int(n_frames), music=music, settings=settings.request(seed, candidates),
                           constraint=constraint, capture_attention=capture)
    gen = pipe.stream(request)
    last = None
    while True:
        try:
            step = next(gen)
        except StopIteration as stop:
            return stop.value.positions, last
        s = getattr(step, "step", step)           # long requests yield LongProgress around the step
        if s.attention is not None and s.index == s.total - 1:
            last = s.attention


def evaluate_checkpoint(checkpoint=None, split="demo:eval", reference=None, settings: EvalSettings | None = None,
                        data_root=None, cache_dir=None, music_dir=None, log=None, pipeline=None) -> dict:
    """Generate motions for every item of ``split`` with the checkpoint and measure them (module docstring).

    ``split``: a split spec, a folder of real ``.npz`` motions, or a list of :class:`EvalItem`.
    ``reference``: the real set for FID/diversity and the real-speed percentile (default: the split's own
    real motions). ``checkpoint`` None is the bundled demo model. Returns the results dict (JSON-ready).
    """
    from core.constraints import Constraint
    from core.pipeline import Pipeline

    settings = settings or EvalSettings()
    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    pipe = pipeline or Pipeline.from_checkpoint(checkpoint, device=settings.device, threads=settings.threads)
    max_frames = settings.max_frames or pipe.window
    load_kw = dict(data_root=data_root, cache_dir=cache_dir, music_dir=music_dir, corpus_kw=_corpus_kw(pipe.config))
    items = _prepare(load_items(split, **load_kw), settings, max_frames, pipe.skeleton)
    if any(abs(it.fps - pipe.fps) > 1e-6 for it in items):
        raise EvaluationError(f"the motions must be at the model's {pipe.fps:g} fps")
    refs = items if reference is None else _prepare(load_items(reference, music=False, **load_kw),
                                                    replace(settings, max_items=None), max_frames, pipe.skeleton)
    _log(log, f"evaluating {len(items)} motions of {len(items[0].positions[0])} joints, up to {max_frames} frames, "
              f"{settings.sampling.steps} {settings.sampling.sampler} steps")

    gens, groups, shuffled, captures = [], [], {}, []
    true_by_name, inbetween, forecast, seeds = {}, {}, {}, []
    music_ok = pipe.has_music
    t_gen = time.perf_counter()
    for i, it in enumerate(items):
        t_item = time.perf_counter()
        seed = settings.sampling.seed + i
        seeds.append(seed)
        n = it.n_frames
        mel = it.mel if (music_ok and it.mel is not None) else None
        k = settings.mm_samples if i < settings.mm_inputs else 1
        capture = bool(settings.attention and mel is not None and it.has_beats)
        beats_ctx = it.beats + mel_frame_shift(it.music_start)
        pos, att = _sample(pipe, n, mel, settings, seed, candidates=k, capture=capture, beats=beats_ctx)
        gens.append(pos[0])
        true_by_name[i] = pos[0]
        if k >= 2:
            groups.append(list(pos))
        if att is not None:
            captures.append((att, beats_ctx))
        if mel is not None and it.has_beats:
            mel_s, beats_s, info = shuffle_music(mel, beats_ctx, settings.shuffle, seed, settings.shuffle_block_s)
            pos_s, _ = _sample(pipe, n, mel_s, settings, seed, beats=beats_s)
            shuffled[i] = (pos_s[0], beats_s - mel_frame_shift(it.music_start), info)
        for s in settings.inbetween_spacings:
            keys = keyframe_frames(n, s)
            if keys.size < n:
                inbetween[(i, s)] = _sample(pipe, n, mel, settings, seed, beats=beats_ctx,
                                            constraint=Constraint.keyframes(it.positions, keys))[0][0]
        if n > settings.forecast_seed + 1:
            forecast[i] = _sample(pipe, n, mel, settings, seed, beats=beats_ctx,
                                  constraint=Constraint.seed_frames(it.positions, settings.forecast_seed))[0][0]
        _log(log, f"  [{i + 1}/{len(items)}] {it.name}: {n} frames, {time.perf_counter() - t_item:.1f} s")
    t_gen = time.perf_counter() - t_gen

    results = measure(items, gens, groups, refs, settings, inbetween=inbetween, forecast=forecast,
                       true_gens=true_by_name, shuffled=shuffled, captures=captures,
                       model_note=None if music_ok else "the model has no music conditioning")
    results["mode"] = "checkpoint"
    results["run"] = {
        "checkpoint": pipe.path, "checkpoint_sha256": checkpoint_sha256(pipe.path) if pipe.path else None,
        "model_card_training": pipe.config.get("training"),
        "split": split if isinstance(split, str) else "given items",
        "reference": "the split's own real motions" if reference is None else
                     (reference if isinstance(reference, str) else "given items"),
        "items": [it.name for it in items], "n_items": len(items), "n_reference": len(refs),
        "frames": [it.n_frames for it in items], "fps": pipe.fps, "skeleton": pipe.skeleton.name,
        "seeds": seeds, "seed_rule": "item i uses seed settings.sampling.seed + i for all its generations",
        "device": str(pipe.device), "started": started, "seconds": time.perf_counter() - t0,
        "seconds_generation": t_gen, **_versions()}
    results["settings"] = settings.to_dict() | {"max_frames_used": max_frames}
    return _finish(results)


# --- folder mode -------------------------------------------------------------------------------------------
def evaluate_folder(generated, reference=None, beats=None, settings: EvalSettings | None = None, data_root=None,
                    cache_dir=None, music_dir=None, log=None) -> dict:
    """Measure a folder of generated ``.npz`` motions (or a list of items) against a reference set.

    Music beats come from each file's meta ``audio``/``music_start`` or from ``beats`` (a JSON file). Files
    sharing ``audio``, ``music_start`` and ``text`` are samples of one input (multimodality). The metrics
    that need the model to generate (in-betweening, forecasting, music use, attention) are reported as
    skipped. ``reference`` (a folder, a split spec or items) is needed for FID and diversity; without it
    the generated set is its own reference (FID 0, stated in the report).
    """
    settings = settings or EvalSettings()
    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    gen_items = load_items(generated, beats=beats)
    gen_items = [it for it in gen_items if it.n_frames >= 3]
    if not gen_items:
        raise EvaluationError("no generated motion has the 3 frames the metrics need")
    if settings.max_items is not None:
        gen_items = gen_items[:settings.max_items]
    sk = gen_items[0].skeleton
    if any(tuple(it.skeleton.joint_names) != tuple(sk.joint_names) for it in gen_items):
        raise EvaluationError("the generated motions are not all on the same skeleton")
    load_kw = dict(data_root=data_root, cache_dir=cache_dir, music_dir=music_dir)
    if reference is not None:
        refs = load_items(reference, music=True, **load_kw)
        refs = [r.cropped(settings.max_frames) if settings.max_frames else r for r in refs if r.n_frames >= 3]
        for r in refs:
            if tuple(r.skeleton.joint_names) != tuple(sk.joint_names):
                raise EvaluationError(f"reference {r.name} is on skeleton {r.skeleton.name!r}, the generated "
                                      f"motions on {sk.name!r}")
    else:
        refs = gen_items
    _log(log, f"measuring {len(gen_items)} generated motions against {len(refs)} reference motions")

    # Ground-truth columns come from the reference set: its own BAS, diversity and physics.
    groups: dict[str, list] = {}
    for it in gen_items:
        if it.group is not None:
            groups.setdefault(it.group, []).append(it.positions)
    gens = [it.positions for it in gen_items]
    results = measure_folder(gen_items, gens, list(groups.values()), refs, settings)
    results["mode"] = "folder"
    checkpoints = sorted({str(m) for m in _file_meta(generated, "checkpoint") if m})
    hashes = {}
    for c in checkpoints:
        try:
            hashes[c] = checkpoint_sha256(c)
        except (OSError, ValueError):
            hashes[c] = None
    results["run"] = {
        "generated": str(generated) if isinstance(generated, (str, Path)) else "given items",
        "reference": None if reference is None else (str(reference) if isinstance(reference, (str, Path))
                                                     else "given items"),
        "checkpoint": ", ".join(checkpoints) or None, "checkpoint_sha256": hashes or None,
        "items": [it.name for it in gen_items], "n_items": len(gen_items), "n_reference": len(refs),
        "frames": [it.n_frames for it in gen_items], "fps": gen_items[0].fps, "skeleton": sk.name,
        "seeds": sorted({s for s in _file_meta(generated, "seed") if isinstance(s, int)}),
        "beats": str(beats) if beats is not None else "from each file's meta 'audio' and 'music_start'",
        "started": started, "seconds": time.perf_counter() - t0, "seconds_generation": 0.0, **_versions()}
    results["settings"] = settings.to_dict()
    return _finish(results)


def _file_meta(generated, key):
    if not isinstance(generated, (str, Path)) or not Path(generated).is_dir():
        return []
    from core.io.npz import load_motion_npz
    out = []
    for f in sorted(Path(generated).glob("*.npz")):
        out.append(load_motion_npz(f)[3].get(key))
    return out
