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

Items (:class:`EvalItem`) come from a *split spec*:

- ``demo:eval`` / ``demo:train``: the demo corpus (:func:`core.data.corpus.build_demo_corpus`), its paired
  examples of that split (held out: the held-out song and the held-out clips);
- ``aistpp:test`` (``val``, ``train``): AIST++'s cross-modal split under ``data_root``, with its music;
- a folder: our motion ``.npz`` files (:mod:`core.io.npz`), each with meta ``audio`` (the song) and
  ``music_start`` (song time of frame 0, s), or with beats from a ``--beats`` JSON.

Beats are seconds from the motion's frame 0; an item's mel window starts at song mel frame
``round(music_start * 31.25)`` and covers the motion (``mel_frames_for``), exactly as the model is conditioned.
Items are cut to their first ``max_frames`` frames and recentred (root x = z = 0 on frame 0, as the training
crops; no metric depends on it). Every number lands in one JSON-ready dict; ``core.evaluation.report``
writes it out with tables and plots.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from core.features.audio import AUDIO_FPS, mel_frames_for, mel_window
from core.io.plain_json import json_safe
from core.skeleton import SMPL22, Skeleton


class EvaluationError(ValueError):
    """An evaluation that cannot run as asked (missing data, unusable files, bad settings)."""


@dataclass
class EvalItem:
    """One motion to evaluate (real, or generated in folder mode) with the music it belongs to.

    ``positions`` ``(N, J, 3)`` float32 world positions; ``beats`` music beat times in seconds from frame 0
    (empty when unknown); ``mel`` ``(mel_frames_for(N), 80)`` log-Mel aligned with frame 0 (None when unknown);
    ``group`` names the input a sample was generated for (folder mode: samples of one input share it).
    """

    name: str
    positions: np.ndarray
    fps: float = 30.0
    skeleton: Skeleton = SMPL22
    beats: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mel: np.ndarray | None = None
    music_start: float = 0.0
    song: str | None = None
    audio: str | None = None
    group: str | None = None
    clip: str | None = None
    mirrored: bool = False

    def __post_init__(self):
        p = np.asarray(self.positions, dtype=np.float32)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != self.skeleton.n_joints:
            raise EvaluationError(f"{self.name}: positions must be (frames, {self.skeleton.n_joints}, 3) on "
                                  f"skeleton {self.skeleton.name!r}, got {p.shape}")
        if not np.isfinite(p).all():
            raise EvaluationError(f"{self.name}: positions contain NaN or infinite values")
        self.positions = p
        b = np.sort(np.asarray(self.beats, dtype=np.float64).reshape(-1))
        self.beats = b[(b >= 0) & (b < self.n_frames / self.fps)]

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def has_beats(self) -> bool:
        return self.beats.size > 0

    def cropped(self, n_frames: int) -> "EvalItem":
        """The first ``n_frames`` frames (beats and mel cut to match)."""
        n = min(int(n_frames), self.n_frames)
        if n == self.n_frames:
            return self
        mel = None if self.mel is None else self.mel[:mel_frames_for(n, self.fps)]
        return replace(self, positions=self.positions[:n], mel=mel, beats=self.beats)

    def recentred(self) -> "EvalItem":
        """Root at x = z = 0 on frame 0, as the model's training crops (no metric depends on it)."""
        p = self.positions.copy()
        p[..., 0] -= p[0, 0, 0]
        p[..., 2] -= p[0, 0, 2]
        return replace(self, positions=p)


def default_cache_dir() -> Path:
    """Where the parsed demo corpus is cached: ``$MOFUSION_CACHE`` or ``~/.cache/mofusion``."""
    env = os.environ.get("MOFUSION_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "mofusion"


# --- the demo corpus ------------------------------------------------------------------------------------
def corpus_items(examples, fps: float = 30.0) -> list[EvalItem]:
    """Items from :class:`core.data.dataset.PairedExample` s with music (text-only examples are left out)."""
    from core.data.dataset import crop_mel

    items = []
    for e in examples:
        if not e.has_music:
            continue
        side = "mirrored" if e.mirrored else "original"
        items.append(EvalItem(
            name=f"{e.clip_name} ({side}) on {e.song_id}", positions=e.positions, fps=float(e.fps),
            beats=e.music_beats_in_span,
            mel=crop_mel(e.mel, 0, e.n_frames, float(e.fps), e.music_start_seconds),
            music_start=float(e.music_start_seconds), song=e.song_id, clip=e.clip_name, mirrored=bool(e.mirrored)))
    return items


def demo_items(split: str = "eval", data_root=None, cache_dir=None, **corpus_kw) -> list[EvalItem]:
    """The demo corpus's paired examples of ``split`` ("eval": held out, or "train")."""
    from core.data.corpus import build_demo_corpus
    from core.paths import data_root as default_root

    if split not in ("eval", "train"):
        raise EvaluationError(f"the demo corpus has the splits 'eval' and 'train', not {split!r}")
    root = Path(data_root) if data_root is not None else default_root()
    corpus = build_demo_corpus(root, cache_dir=cache_dir, **corpus_kw)
    examples = corpus.eval if split == "eval" else corpus.train
    items = corpus_items(examples)
    if not items:
        raise EvaluationError(f"the demo corpus has no paired examples in its {split!r} split")
    return items


# --- AIST++ -----------------------------------------------------------------------------------------------
def aistpp_items(split: str, data_root, music_dir=None, fps: float = 30.0) -> list[EvalItem]:
    """AIST++ sequences of a cross-modal split with their music (sequences whose song is absent are skipped)."""
    from core.data.aistpp import AISTPPDataset
    from core.features.audio import load_audio, log_mel
    from core.features.beats import beat_times

    if data_root is None:
        raise EvaluationError("an AIST++ split needs --data-root: the AIST++ folder with motions/ and splits/")
    ds = AISTPPDataset(data_root, music_dir=music_dir)
    songs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    items = []
    for seq in ds.split(split):
        clip = ds.load(seq, fps=fps)
        if clip.music is None:
            continue
        if clip.music not in songs:
            audio = load_audio(clip.music)
            songs[clip.music] = (log_mel(audio.samples, audio.sr), beat_times(audio.samples, audio.sr))
        mel, beats = songs[clip.music]
        items.append(EvalItem(name=seq, positions=clip.positions, fps=fps, beats=beats,
                              mel=mel_window(mel, 0.0, clip.n_frames, fps), song=clip.meta.get("music_id"),
                              audio=clip.music))
    if not items:
        raise EvaluationError(f"no AIST++ sequence of the {split!r} split has its music at {ds.music_dir}")
    return items


# --- folders of .npz files ---------------------------------------------------------------------------------
def _beats_from_json(path: Path):
    """A ``--beats`` file: a list of seconds, ``{"beats_seconds": [...]}`` (both for every file) or
    ``{file stem: [...] or {"beats_seconds": [...]}}`` per file. Times are on the song's clock."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise EvaluationError(f"beats file {path} does not exist") from None
    except json.JSONDecodeError as e:
        raise EvaluationError(f"beats file {path} is not valid JSON ({e})") from None

    def times(v, where):
        if isinstance(v, dict):
            v = v.get("beats_seconds", v.get("beats"))
        try:
            a = np.asarray(v, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            a = None
        if a is None or not np.isfinite(a).all():
            raise EvaluationError(f"beats file {path}: {where} is not a list of beat times in seconds")
        return a

    if isinstance(data, list) or (isinstance(data, dict) and ("beats_seconds" in data or "beats" in data)):
        return times(data, "the beat list")
    if isinstance(data, dict):
        return {str(k): times(v, f"entry {k!r}") for k, v in data.items()}
    raise EvaluationError(f"beats file {path} must hold a list of beat times or a mapping file name -> list")


class _SongBeats:
    """Beats of songs named in NPZ metadata: a ``<song>.beats.json`` beside the song if there is one
    (exact, e.g. from a tempo map), else librosa's tracker on the audio. Each song is read once."""

    def __init__(self):
        self._cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, audio: str, base: Path) -> tuple[np.ndarray, np.ndarray]:
        from core.features.audio import load_audio, log_mel
        from core.features.beats import beat_times

        p = Path(audio)
        if not p.is_absolute() and not p.exists():
            p = base / p
        key = str(p)
        if key not in self._cache:
            if not p.is_file():
                raise EvaluationError(f"the song {audio} named in the motion files' metadata does not exist; "
                                      "give --beats instead")
            clip = load_audio(p)
            sidecar = p.with_suffix(".beats.json")
            if sidecar.is_file():
                beats = _beats_from_json(sidecar)
                if isinstance(beats, dict):
                    raise EvaluationError(f"{sidecar} must hold one beat list for its song")
            else:
                beats = beat_times(clip.samples, clip.sr)
            self._cache[key] = (np.asarray(beats, np.float64), log_mel(clip.samples, clip.sr))
        return self._cache[key]


def npz_items(folder, beats=None, music: bool = True) -> list[EvalItem]:
    """Every ``*.npz`` motion in ``folder`` (sorted) as an item.

    Beats (seconds on the song's clock, shifted by meta ``music_start``): from ``beats`` (a ``--beats``
    JSON path, see :func:`_beats_from_json`) when given, else from meta ``audio``. ``music=False`` skips the
    audio (reference sets whose BAS is not needed). Samples with the same ``audio``, ``music_start`` and
    ``text`` metadata form one group (multimodality).
    """
    from core.io.npz import load_motion_npz

    folder = Path(folder)
    if not folder.is_dir():
        raise EvaluationError(f"motion folder {folder} does not exist")
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise EvaluationError(f"{folder} holds no .npz motion files")
    given = _beats_from_json(Path(beats)) if beats is not None else None
    songs = _SongBeats()
    items = []
    for f in files:
        positions, fps, skeleton, meta = load_motion_npz(f)
        if positions.ndim == 4:
            positions = positions[0]
        start = float(meta.get("music_start", 0.0) or 0.0)
        audio = meta.get("audio")
        b = np.zeros(0)
        mel = None
        if isinstance(given, dict):
            if f.stem in given:
                b = given[f.stem] - start
        elif given is not None:
            b = given - start
        elif music and audio:
            song_beats, song_mel = songs.get(str(audio), folder)
            b = song_beats - start
            mel = mel_window(song_mel, start, positions.shape[0], fps)
        group = json.dumps([audio, round(start, 4), meta.get("text")]) if (audio or meta.get("text")) else None
        items.append(EvalItem(name=f.stem, positions=positions, fps=fps, skeleton=skeleton, beats=b, mel=mel,
                              music_start=start, song=Path(str(audio)).stem if audio else None,
                              audio=str(audio) if audio else None, group=group))
    return items


def load_items(spec, data_root=None, cache_dir=None, beats=None, music_dir=None, corpus_kw=None,
               music: bool = True) -> list[EvalItem]:
    """Items named by a split spec (module docstring) or a folder path."""
    if isinstance(spec, (list, tuple)):
        return list(spec)
    text = str(spec)
    if Path(text).is_dir():
        return npz_items(text, beats=beats, music=music)
    kind, _, split = text.partition(":")
    if kind == "demo":
        return demo_items(split or "eval", data_root=data_root,
                          cache_dir=cache_dir if cache_dir is not None else default_cache_dir(), **(corpus_kw or {}))
    if kind == "aistpp":
        return aistpp_items(split or "test", data_root, music_dir=music_dir)
    raise EvaluationError(f"{text!r} is neither a folder of .npz motions nor a split "
                          "(demo:eval, demo:train, aistpp:test, aistpp:val)")


def mel_frame_shift(music_start: float) -> float:
    """Seconds from the mel window's first frame (song frame ``round(start * 31.25)``) to motion frame 0."""
    return float(music_start) - round(float(music_start) * AUDIO_FPS) / AUDIO_FPS


# =====================================================================================================
# The suite
# =====================================================================================================
SHUFFLES = ("blocks", "shift")
BONE_STD_LIMIT_CM = 2.0
FAMILIES = ("beat_alignment", "fid", "diversity", "multimodality", "physical", "inbetweening", "forecasting",
            "music_use", "attention")


@dataclass
class EvalSettings:
    """How motions are generated and measured. Defaults are sized for a CPU; the paper uses K = 50 samples.

    ``max_frames``: items are cut to their first ``max_frames`` frames (None: the model's training window).
    ``mm_inputs`` items get ``mm_samples`` samples each for multimodality (0 turns it off).
    ``shuffle``: how the music is destroyed for the music-use test: ``"blocks"`` permutes blocks of
    ``shuffle_block_s`` seconds of mel frames; ``"shift"`` rolls the mel circularly by a random whole number
    of beats plus half a beat (never beat-aligned).
    """

    sampler: str = "dpmpp"
    steps: int = 20
    eta: float = 0.0
    guidance: float = 2.5
    enforcement: str = "propagate"
    rigid: bool = False                       # rebuild the motions on rigid bones (a sampling option)
    seed: int = 0
    max_items: int | None = None
    max_frames: int | None = None
    min_frames: int = 48
    mm_samples: int = 5
    mm_inputs: int = 3
    inbetween_spacings: tuple[int, ...] = (15, 30)
    forecast_seed: int = 40
    shuffle: str = "blocks"
    shuffle_block_s: float = 0.5
    attention: bool = True
    attention_window_s: float = 0.05          # ±1.5 mel frames: about a quarter of the frames at 150 BPM
    device: str = "auto"
    threads: int | None = None

    def __post_init__(self):
        self.inbetween_spacings = tuple(int(s) for s in self.inbetween_spacings)
        checks = [
            (self.steps >= 1, f"steps must be >= 1, got {self.steps}"),
            (self.seed >= 0, f"the seed must be >= 0, got {self.seed}"),
            (self.max_items is None or self.max_items >= 1, f"max items must be >= 1, got {self.max_items}"),
            (self.max_frames is None or self.max_frames >= 8, f"max frames must be >= 8, got {self.max_frames}"),
            (self.mm_samples >= 2 or self.mm_inputs == 0,
             f"multimodality needs at least 2 samples per input, got {self.mm_samples}"),
            (self.mm_inputs >= 0, f"multimodality inputs must be >= 0, got {self.mm_inputs}"),
            (all(s >= 2 for s in self.inbetween_spacings),
             f"keyframe spacings must be >= 2 frames, got {self.inbetween_spacings}"),
            (self.forecast_seed >= 1, f"forecasting needs >= 1 seed frame, got {self.forecast_seed}"),
            (self.shuffle in SHUFFLES, f"shuffle must be one of {', '.join(SHUFFLES)}, got {self.shuffle!r}"),
            (self.shuffle_block_s > 0, f"the shuffle block must be > 0 s, got {self.shuffle_block_s}"),
        ]
        for ok, message in checks:
            if not ok:
                raise EvaluationError(f"evaluation settings: {message}")

    def to_dict(self) -> dict:
        return asdict(self)


# --- music shuffling ----------------------------------------------------------------------------------------
def shuffle_music(mel: np.ndarray, beats_ctx: np.ndarray, mode: str, seed: int, block_s: float = 0.5,
                  audio_fps: float = AUDIO_FPS) -> tuple[np.ndarray, np.ndarray, dict]:
    """The same music out of time: ``(mel', beats', info)``.

    ``beats_ctx`` are beat times on the mel window's clock (0 = mel frame 0); ``beats'`` are where those
    beats went in ``mel'`` (for the real motion's chance-level BAS). ``"blocks"``: mel blocks of ``block_s``
    seconds (rounded to whole mel frames) randomly permuted (never the identity when there are >= 2 blocks);
    ``"shift"``: ``np.roll`` by ``(k + 1/2)`` median beat periods, k a random whole number.
    """
    mel = np.asarray(mel, dtype=np.float32)
    la = mel.shape[0]
    rng = np.random.default_rng([int(seed), 0x5A0F])
    frames = np.asarray(beats_ctx, dtype=np.float64) * audio_fps
    if mode == "blocks":
        b = max(1, int(round(block_s * audio_fps)))
        n_blocks = int(np.ceil(la / b))
        perm = np.arange(n_blocks)
        if n_blocks >= 2:
            while np.array_equal(perm, np.arange(n_blocks)):
                perm = rng.permutation(n_blocks)
        padded = np.concatenate([mel, np.repeat(mel[-1:], n_blocks * b - la, axis=0)])
        out = padded.reshape(n_blocks, b, -1)[perm].reshape(n_blocks * b, -1)[:la]
        where = np.empty(n_blocks, dtype=np.int64)
        where[perm] = np.arange(n_blocks)            # input block -> its output position
        # Mel frame k is centred on k / fps, so a beat travels with the block of its nearest frame.
        src = np.clip((np.round(frames) // b).astype(np.int64), 0, n_blocks - 1)
        moved = frames + (where[src] - src) * b
        info = {"mode": "blocks", "block_frames": b, "block_seconds": b / audio_fps,
                "description": f"mel frames permuted in random blocks of {b} frames ({b / audio_fps:.3f} s)"}
    elif mode == "shift":
        period = float(np.median(np.diff(beats_ctx))) if np.size(beats_ctx) >= 2 else 0.5
        max_beats = max(1, int(la / audio_fps / period) - 1)
        k = int(rng.integers(0, max_beats))
        off = int(round((k + 0.5) * period * audio_fps)) % max(la, 1)
        out = np.roll(mel, off, axis=0)
        moved = (frames + off) % la
        info = {"mode": "shift", "offset_frames": off, "offset_seconds": off / audio_fps,
                "description": f"mel rolled circularly by {off} frames ({off / audio_fps:.3f} s = "
                               f"{k} + 1/2 beat periods of {period:.3f} s)"}
    else:
        raise EvaluationError(f"unknown shuffle {mode!r}; choose one of {', '.join(SHUFFLES)}")
    moved = np.sort(moved[(moved >= 0) & (moved < la)]) / audio_fps
    return np.ascontiguousarray(out), moved, info


# --- small helpers -------------------------------------------------------------------------------------------
def keyframe_frames(n_frames: int, spacing: int) -> np.ndarray:
    """Keyframes every ``spacing`` frames from frame 0, plus the last frame (so no frame is extrapolated)."""
    return np.unique(np.concatenate([np.arange(0, n_frames, int(spacing)), [n_frames - 1]]))


def transition_speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Per transition, the fastest joint's speed in m/s (the definition of :func:`core.metrics.seam_velocity`)."""
    p = np.asarray(positions, dtype=np.float64)
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * float(fps)


def _mean(values):
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def _try(fn, *args, **kw):
    """``fn(...)`` or None when the metric cannot be computed on this input (MetricError)."""
    from core.metrics import MetricError

    try:
        return fn(*args, **kw)
    except MetricError:
        return None


def _cm(x):
    return None if x is None else 100.0 * float(x)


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


# --- the metric families -------------------------------------------------------------------------------------
def _bas_family(items, gens) -> tuple[dict, str | None]:
    from core.metrics import bas_bailando, bas_fact

    rows = []
    for it, g in zip(items, gens):
        if not it.has_beats:
            continue
        rows.append({"item": it.name, "song": it.song,
                     "fact_model": _try(bas_fact, g, it.beats, it.fps),
                     "fact_ground_truth": _try(bas_fact, it.positions, it.beats, it.fps),
                     "bailando_model": _try(bas_bailando, g, it.beats, it.fps),
                     "bailando_ground_truth": _try(bas_bailando, it.positions, it.beats, it.fps)})
    out = {"fact": {"model": None, "ground_truth": None}, "bailando": {"model": None, "ground_truth": None},
           "per_item": rows, "per_song": {}}
    if not rows:
        return out, "no motion has music beats (give NPZ metadata 'audio'/'music_start' or --beats)"
    for d in ("fact", "bailando"):
        out[d] = {"model": _mean(r[f"{d}_model"] for r in rows),
                  "ground_truth": _mean(r[f"{d}_ground_truth"] for r in rows), "n": len(rows)}
    songs = sorted({r["song"] or "?" for r in rows})
    for s in songs:
        sel = [r for r in rows if (r["song"] or "?") == s]
        out["per_song"][s] = {k: _mean(r[k] for r in sel) for k in
                              ("fact_model", "fact_ground_truth", "bailando_model", "bailando_ground_truth")}
        out["per_song"][s]["n"] = len(sel)
    return out, None


def _features(motions, kind: str, skeleton, fps: float):
    from core.metrics import MetricError, geometric_features, kinetic_features

    try:
        if kind == "k":
            return np.stack([kinetic_features(m, fps) for m in motions])
        return np.stack([geometric_features(m, skeleton) for m in motions])
    except MetricError:
        return None


def _fid_div_family(gens, reals, refs, skeleton, fps) -> tuple[dict, dict, str | None]:
    from core.metrics import diversity, frechet_distance

    fid = {"fid_k": {"model": None, "ground_truth": None}, "fid_g": {"model": None, "ground_truth": None}}
    div = {"div_k": {"model": None, "ground_truth": None}, "div_g": {"model": None, "ground_truth": None}}
    reason = None
    for kind in ("k", "g"):
        fg, fr, fref = (_features(m, kind, skeleton, fps) for m in (gens, reals, refs))
        if fg is None or fref is None:
            reason = (f"{'kinetic' if kind == 'k' else 'geometric'} features cannot be computed on these "
                      f"motions (skeleton {skeleton.name!r}, or clips under 3 frames)")
            continue
        if len(gens) >= 2 and len(refs) >= 2:
            real_ok = fr is not None and len(fr) >= 2
            fid[f"fid_{kind}"] = {"model": _try(frechet_distance, fg, fref),
                                  "ground_truth": _try(frechet_distance, fr, fref) if real_ok else None}
            div[f"div_{kind}"] = {"model": _try(diversity, fg, fref),
                                  "ground_truth": _try(diversity, fr, fref) if real_ok else None}
        else:
            reason = "FID and diversity need at least 2 generated and 2 reference motions"
    fid["n_generated"], fid["n_reference"] = len(gens), len(refs)
    return fid, div, reason


def _multimodality_family(groups, refs, skeleton, fps) -> tuple[dict, str | None]:
    from core.metrics import multimodality
    from core.metrics.fid import normalize_by_reference

    out = {"mm_k": {"model": None}, "mm_g": {"model": None}, "samples_per_input": None, "n_inputs": 0,
           "pairs": "all unordered pairs of each input's samples"}
    groups = [g for g in groups if len(g) >= 2]
    if not groups:
        return out, "no input has 2 or more samples"
    out["samples_per_input"] = int(min(len(g) for g in groups))
    out["n_inputs"] = len(groups)
    for kind in ("k", "g"):
        fref = _features(refs, kind, skeleton, fps)
        feats = [_features(g, kind, skeleton, fps) for g in groups]
        if fref is None or any(f is None for f in feats):
            continue
        normed = [normalize_by_reference(f, fref)[0] for f in feats]
        out[f"mm_{kind}"] = {"model": _try(multimodality, normed, n_pairs=None)}
    return out, None


def _physical_family(items, gens) -> dict:
    from core.metrics import bone_length_consistency, foot_skating_ratio, pfc, symmetry_error

    sk = items[0].skeleton
    fps = items[0].fps
    out = {}

    def both(fn):
        return {"model": _mean(_try(fn, g) for g in gens),
                "ground_truth": _mean(_try(fn, it.positions) for it in items)}

    out["pfc"] = both(lambda p: pfc(p, sk, fps))
    out["foot_skating_ratio"] = both(lambda p: foot_skating_ratio(p, sk, fps))
    out["symmetry_cm"] = {k: _cm(v) for k, v in both(lambda p: symmetry_error(p, sk)).items()}
    per_bone = {}
    for who, motions in (("model", gens), ("ground_truth", [it.positions for it in items])):
        stds = [r["per_bone"] for r in (_try(bone_length_consistency, m, sk) for m in motions) if r is not None]
        per_bone[who] = None if not stds else 100.0 * np.stack(stds)        # (clips, bones) cm
    out["bone_std_cm_mean"] = {k: None if v is None else float(v.mean()) for k, v in per_bone.items()}
    out["bone_std_cm_max_bone"] = {k: None if v is None else float(v.mean(axis=0).max()) for k, v in per_bone.items()}
    out["bone_std_cm_worst"] = {k: None if v is None else float(v.max()) for k, v in per_bone.items()}
    names = [f"{sk.joint_names[p]}-{sk.joint_names[c]}" for p, c in sk.bones]
    out["per_bone_std_cm"] = {"bones": names, **{k: None if v is None else v.mean(axis=0).tolist()
                                                  for k, v in per_bone.items()}}
    return out


def _inbetween_family(items, results: dict, spacings) -> tuple[dict, str | None]:
    from core.metrics import inbetween_error, linear_interpolation

    out = {"spacings": list(spacings)}
    reason = None
    for s in spacings:
        rows = []
        for i, it in enumerate(items):
            g = results.get((i, s))
            if g is None:
                continue
            keys = keyframe_frames(it.n_frames, s)
            rows.append({"item": it.name,
                         "model_cm": _cm(_try(inbetween_error, g, it.positions, keys)),
                         "linear_cm": _cm(_try(inbetween_error, linear_interpolation(it.positions, keys),
                                               it.positions, keys))})
        out[f"every_{s}"] = {"model_cm": _mean(r["model_cm"] for r in rows),
                             "linear_cm": _mean(r["linear_cm"] for r in rows), "n": len(rows), "per_item": rows}
        if not rows:
            reason = f"no motion long enough for keyframes every {s} frames"
    return out, reason


def _forecast_family(items, results: dict, n_seed: int, refs) -> tuple[dict, str | None]:
    from core.metrics import forecast_error, seam_velocity, zero_velocity

    out = {"seed_frames": int(n_seed), "model_cm": None, "zero_velocity_cm": None, "seam_speed_mps": None,
           "seam_speed_max_mps": None, "ground_truth_seam_speed_mps": None, "real_p95_mps": None,
           "real_p99_mps": None, "fraction_within_clip_p99": None, "per_item": []}
    pooled = [transition_speeds(r.positions, r.fps) for r in refs if r.n_frames >= 2]
    if pooled:
        p95, p99 = np.percentile(np.concatenate(pooled), [95, 99])
        out["real_p95_mps"], out["real_p99_mps"] = float(p95), float(p99)
    rows = []
    for i, it in enumerate(items):
        g = results.get(i)
        if g is None:
            continue
        sv = _try(seam_velocity, g, n_seed, it.fps, reference=it.positions)
        gt = _try(seam_velocity, it.positions, n_seed, it.fps, reference=it.positions)
        rows.append({"item": it.name,
                     "model_cm": _cm(_try(forecast_error, g, it.positions, n_seed)),
                     "zero_velocity_cm": _cm(_try(forecast_error, zero_velocity(it.positions, n_seed),
                                                  it.positions, n_seed)),
                     "seam_speed_mps": None if sv is None else sv.seam_speed,
                     "clip_p99_mps": None if sv is None else sv.p99,
                     "within_clip_p99": None if sv is None else bool(not sv.exceeds_p99),
                     "ground_truth_seam_speed_mps": None if gt is None else gt.seam_speed})
    out["per_item"] = rows
    if not rows:
        return out, f"no motion is longer than the {n_seed} seed frames"
    for k in ("model_cm", "zero_velocity_cm", "seam_speed_mps", "ground_truth_seam_speed_mps"):
        out[k] = _mean(r[k] for r in rows)
    seams = [r["seam_speed_mps"] for r in rows if r["seam_speed_mps"] is not None]
    out["seam_speed_max_mps"] = float(max(seams)) if seams else None
    within = [r["within_clip_p99"] for r in rows if r["within_clip_p99"] is not None]
    out["fraction_within_clip_p99"] = float(np.mean(within)) if within else None
    return out, None


def _music_use_family(items, true_gens: dict, shuffled: dict) -> tuple[dict, str | None]:
    """``true_gens[i]``: item i's dance for its music; ``shuffled[i] = (dance, moved beats, shuffle info)``."""
    from core.metrics import bas_bailando, bas_fact

    infos = [v[2] for v in shuffled.values()]
    info = None
    if infos:
        info = dict(infos[0])
        if info["mode"] == "shift":
            info = {"mode": "shift", "description": "mel rolled circularly by k + 1/2 median beat periods, k a "
                                                    "random whole number per motion (offsets per motion below)"}
    out = {"shuffle": info, "per_item": []}
    for d in ("bas_fact", "bas_bailando"):
        out[d] = {"true": None, "shuffled": None, "ground_truth_true": None, "ground_truth_shuffled": None}
    rows = []
    for i, it in enumerate(items):
        if i not in shuffled:
            continue
        g_shuf, beats_shuf, item_info = shuffled[i]
        g_true = true_gens[i]
        row = {"item": it.name, "shuffle": item_info}
        for d, fn in (("bas_fact", bas_fact), ("bas_bailando", bas_bailando)):
            row[d] = {"true": _try(fn, g_true, it.beats, it.fps), "shuffled": _try(fn, g_shuf, it.beats, it.fps),
                      "ground_truth_true": _try(fn, it.positions, it.beats, it.fps),
                      "ground_truth_shuffled": _try(fn, it.positions, beats_shuf, it.fps) if beats_shuf.size else None}
        rows.append(row)
    out["per_item"] = rows
    if not rows:
        return out, "needs a music-conditioned model and motions with music beats"
    for d in ("bas_fact", "bas_bailando"):
        out[d] = {k: _mean(r[d][k] for r in rows) for k in
                  ("true", "shuffled", "ground_truth_true", "ground_truth_shuffled")}
        out[d]["n"] = len(rows)
    return out, None


def _attention_family(captures: list, window_s: float) -> tuple[dict, str | None]:
    from core.metrics import attention_beat_mass, attention_on_beat_curve

    out = {"levels": {}, "curve": {"offsets_s": None}, "window_s": float(window_s), "step": "last", "n": 0}
    if not captures:
        return out, "needs a music-conditioned model that records attention, and motions with music beats"
    per_level: dict[str, list] = {}
    curves: dict[str, list] = {}
    offsets = None
    for capture, beats_ctx in captures:
        levels = [lvl for lvl in LEVEL_ORDER if lvl in capture.maps] + ["all"]
        for lvl in levels:
            a = capture.music_attention(None if lvl == "all" else lvl)
            m = _try(attention_beat_mass, a, beats_ctx, window_s=window_s)
            c = _try(attention_on_beat_curve, a, beats_ctx)
            if m is not None:
                per_level.setdefault(lvl, []).append(m)
            if c is not None:
                offsets = c[0]
                curves.setdefault(lvl, []).append(c[1] / max(_nanmean(c[1]), 1e-12))
    for lvl, ms in per_level.items():
        frac = float(np.mean([m.fraction for m in ms]))
        uni = float(np.mean([m.uniform_fraction for m in ms]))
        out["levels"][lvl] = {"fraction": frac, "uniform_fraction": uni, "ratio": frac / uni if uni > 0 else None,
                              "n": len(ms)}
    if offsets is not None:
        out["curve"] = {"offsets_s": offsets.tolist(), "normalisation": "each curve divided by its own mean",
                        **{lvl: _nan_to_none(_nanmean_columns(np.stack(cs))) for lvl, cs in curves.items()}}
    out["n"] = len(captures)
    return out, None if out["levels"] else "no music beat lies within the attention maps"


def _nanmean(a) -> float:
    a = np.asarray(a, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def _nanmean_columns(a: np.ndarray) -> np.ndarray:
    """Column means ignoring NaN; NaN (without a warning) where a column has no number."""
    ok = np.isfinite(a)
    count = ok.sum(axis=0)
    total = np.where(ok, a, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _nan_to_none(a) -> list:
    return [None if not np.isfinite(x) else float(x) for x in np.asarray(a, dtype=np.float64)]


LEVEL_ORDER = ("down0", "down1", "down2", "mid", "up2", "up1", "up0")


# --- quality checks -----------------------------------------------------------------------------------------
MUSIC_MARGIN_SE = 2.0


def _paired_margin(rows: list[dict], key: str) -> tuple[float, float] | None:
    """Mean and standard error of ``true - shuffled`` over the dances scored both ways (None below 2)."""
    d = [r[key]["true"] - r[key]["shuffled"] for r in rows
         if r.get(key, {}).get("true") is not None and r[key].get("shuffled") is not None]
    if len(d) < 2:
        return None
    d = np.asarray(d, dtype=np.float64)
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d)))


def quality_checks(results: dict) -> list[dict]:
    """The four quality checks of the evaluation issue, with their numbers; ``passed`` None when not run."""
    m = results["metrics"]
    checks = []
    ib = m["inbetweening"]
    rows = [(s, ib.get(f"every_{s}", {}).get("model_cm"), ib.get(f"every_{s}", {}).get("linear_cm"))
            for s in (15, 30)]
    ok = None if any(r[1] is None or r[2] is None for r in rows) else all(r[1] < r[2] for r in rows)
    checks.append({"name": "in-betweening beats linear interpolation",
                   "rule": "mean joint error on the generated frames < linear interpolation's, keyframes every "
                           "15 and every 30 frames",
                   "passed": ok, "numbers": {f"every_{s}": {"model_cm": a, "linear_cm": b} for s, a, b in rows}})
    mu = m["music_use"]
    pairs = {d: (mu[d]["true"], mu[d]["shuffled"]) for d in ("bas_fact", "bas_bailando")}
    margins = {d: _paired_margin(mu.get("per_item", []), d) for d in pairs}
    ok = None
    if not any(a is None or b is None for a, b in pairs.values()):
        # "Higher" must stand out from the noise: the per-dance difference true - shuffled (same seed, same
        # dance) averaged, more than MUSIC_MARGIN_SE standard errors above zero, in both definitions.
        ok = all(mg is not None and mg[0] > MUSIC_MARGIN_SE * mg[1] for mg in margins.values())
    checks.append({"name": "the dance follows its music",
                   "rule": "BAS for the true song > BAS for the same song shuffled in time, in both definitions "
                           "(FACT and Bailando), scored against the true beats: the mean per-dance difference more "
                           f"than {MUSIC_MARGIN_SE:g} standard errors above zero",
                   "passed": ok, "numbers": {d: {"true": a, "shuffled": b,
                                                 "margin": None if margins[d] is None else margins[d][0],
                                                 "margin_se": None if margins[d] is None else margins[d][1]}
                                             for d, (a, b) in pairs.items()}})
    worst = m["physical"]["bone_std_cm_max_bone"]["model"]
    checks.append({"name": "bone lengths stay constant",
                   "rule": f"per-bone std of the length across frames (mean over the dances) <= "
                           f"{BONE_STD_LIMIT_CM:g} cm for every bone",
                   "passed": None if worst is None else bool(worst <= BONE_STD_LIMIT_CM),
                   "numbers": {"worst_bone_cm": worst, "mean_cm": m["physical"]["bone_std_cm_mean"]["model"],
                               "limit_cm": BONE_STD_LIMIT_CM}})
    fc = m["forecasting"]
    seam, p99 = fc["seam_speed_max_mps"], fc["real_p99_mps"]
    checks.append({"name": "forecasts continue their seed without a jump",
                   "rule": f"speed at the seam after {fc['seed_frames']} seed frames (fastest joint) <= the 99th "
                           "percentile of the real held-out motion's frame-to-frame speed, for every forecast",
                   "passed": None if seam is None or p99 is None else bool(seam <= p99),
                   "numbers": {"max_seam_speed_mps": seam, "mean_seam_speed_mps": fc["seam_speed_mps"],
                               "real_p99_mps": p99}})
    return checks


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


def spread(items: list[EvalItem], n: int) -> list[EvalItem]:
    """``n`` items taken round-robin over their songs (each song's items in their order), so that a short
    evaluation still covers every song: the first ``n`` of a corpus would all be one song or one clip."""
    by_song: dict[str, list[EvalItem]] = {}
    for it in items:
        by_song.setdefault(it.song or "", []).append(it)
    queues = [list(v) for v in by_song.values()]
    out: list[EvalItem] = []
    while len(out) < n and any(queues):
        for q in queues:
            if q and len(out) < n:
                out.append(q.pop(0))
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
            capture: bool = False):
    """``(positions (K, N, J, 3), AttentionCapture of the last step or None)``."""
    from core.diffusion.sampler import SampleRequest

    request = SampleRequest(n_frames=int(n_frames), music=mel if pipe.has_music else None, sampler=settings.sampler,
                            steps=settings.steps, eta=settings.eta, guidance_music=settings.guidance,
                            seed=int(seed), candidates=int(candidates), constraint=constraint,
                            enforcement=settings.enforcement, capture_attention=capture,
                            rigid_parents=pipe.skeleton.parents if settings.rigid else None)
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
    from core.diffusion.constraints import Constraint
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
              f"{settings.steps} {settings.sampler} steps")

    gens, groups, shuffled, captures = [], [], {}, []
    true_by_name, inbetween, forecast, seeds = {}, {}, {}, []
    music_ok = pipe.has_music
    t_gen = time.perf_counter()
    for i, it in enumerate(items):
        t_item = time.perf_counter()
        seed = settings.seed + i
        seeds.append(seed)
        n = it.n_frames
        mel = it.mel if (music_ok and it.mel is not None) else None
        k = settings.mm_samples if i < settings.mm_inputs else 1
        capture = bool(settings.attention and mel is not None and it.has_beats)
        pos, att = _sample(pipe, n, mel, settings, seed, candidates=k, capture=capture)
        gens.append(pos[0])
        true_by_name[i] = pos[0]
        if k >= 2:
            groups.append(list(pos))
        beats_ctx = it.beats + mel_frame_shift(it.music_start)
        if att is not None:
            captures.append((att, beats_ctx))
        if mel is not None and it.has_beats:
            mel_s, beats_s, info = shuffle_music(mel, beats_ctx, settings.shuffle, seed, settings.shuffle_block_s)
            pos_s, _ = _sample(pipe, n, mel_s, settings, seed)
            shuffled[i] = (pos_s[0], beats_s - mel_frame_shift(it.music_start), info)
        for s in settings.inbetween_spacings:
            keys = keyframe_frames(n, s)
            if keys.size < n:
                inbetween[(i, s)] = _sample(pipe, n, mel, settings, seed,
                                                  constraint=Constraint.keyframes(it.positions, keys))[0][0]
        if n > settings.forecast_seed + 1:
            forecast[i] = _sample(pipe, n, mel, settings, seed,
                                        constraint=Constraint.seed_frames(it.positions, settings.forecast_seed))[0][0]
        _log(log, f"  [{i + 1}/{len(items)}] {it.name}: {n} frames, {time.perf_counter() - t_item:.1f} s")
    t_gen = time.perf_counter() - t_gen

    results = _measure(items, gens, groups, refs, settings, inbetween=inbetween, forecast=forecast,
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
        "seeds": seeds, "seed_rule": "item i uses seed settings.seed + i for all its generations",
        "device": str(pipe.device), "started": started, "seconds": time.perf_counter() - t0,
        "seconds_generation": t_gen, **_versions()}
    results["settings"] = settings.to_dict() | {"max_frames_used": max_frames}
    return _finish(results)


def _measure(items, gens, groups, refs, settings, inbetween=None, forecast=None, true_gens=None, shuffled=None,
             captures=None, model_note=None) -> dict:
    sk, fps = items[0].skeleton, items[0].fps
    skipped = {}
    metrics = {}
    metrics["beat_alignment"], why = _bas_family(items, gens)
    if why:
        skipped["beat_alignment"] = why
    metrics["fid"], metrics["diversity"], why = _fid_div_family(gens, [it.positions for it in items],
                                                                [r.positions for r in refs], sk, fps)
    if why:
        skipped["fid"] = skipped["diversity"] = why
    metrics["multimodality"], why = _multimodality_family(groups, [r.positions for r in refs], sk, fps)
    if why:
        skipped["multimodality"] = why
    metrics["physical"] = _physical_family(items, gens)
    no_model = "needs a checkpoint: the suite must generate these itself (folder mode only measures given files)"
    if inbetween is None:
        metrics["inbetweening"], _ = _inbetween_family(items, {}, settings.inbetween_spacings)
        metrics["forecasting"], _ = _forecast_family(items, {}, settings.forecast_seed, refs)
        metrics["music_use"], _ = _music_use_family(items, {}, {})
        metrics["attention"], _ = _attention_family([], settings.attention_window_s)
        for fam in ("inbetweening", "forecasting", "music_use", "attention"):
            skipped[fam] = no_model
    else:
        metrics["inbetweening"], why = _inbetween_family(items, inbetween, settings.inbetween_spacings)
        if why:
            skipped["inbetweening"] = why
        metrics["forecasting"], why = _forecast_family(items, forecast, settings.forecast_seed, refs)
        if why:
            skipped["forecasting"] = why
        metrics["music_use"], why = _music_use_family(items, true_gens, shuffled)
        if why:
            skipped["music_use"] = model_note or why
        metrics["attention"], why = _attention_family(captures or [], settings.attention_window_s)
        if why:
            skipped["attention"] = model_note or (why if settings.attention else "turned off in the settings")
    return {"metrics": metrics, "skipped": skipped}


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
    results = _measure_folder(gen_items, gens, list(groups.values()), refs, settings)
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


def _measure_folder(gen_items, gens, groups, refs, settings) -> dict:
    """Folder mode: the model column from the files, the ground-truth column from the reference set."""
    from core.metrics import bas_bailando, bas_fact

    res = _measure(gen_items, gens, groups, refs, settings)
    m = res["metrics"]
    # _measure took the generated files as their own "real" items; put the reference set in those columns.
    ba = m["beat_alignment"]
    for d, fn in (("fact", bas_fact), ("bailando", bas_bailando)):
        ba[d]["ground_truth"] = _mean(_try(fn, r.positions, r.beats, r.fps) for r in refs if r.has_beats)
    for r in ba["per_item"]:
        r["fact_ground_truth"] = r["bailando_ground_truth"] = None
    for s in ba["per_song"].values():
        s["fact_ground_truth"] = s["bailando_ground_truth"] = None
    for s in {r.song or "?" for r in refs if r.has_beats}:
        sel = [r for r in refs if r.has_beats and (r.song or "?") == s]
        entry = ba["per_song"].setdefault(s, {"fact_model": None, "bailando_model": None, "n": 0})
        entry["fact_ground_truth"] = _mean(_try(bas_fact, r.positions, r.beats, r.fps) for r in sel)
        entry["bailando_ground_truth"] = _mean(_try(bas_bailando, r.positions, r.beats, r.fps) for r in sel)
    sk, fps = gen_items[0].skeleton, gen_items[0].fps
    ref_pos = [r.positions for r in refs]
    fid, div, _ = _fid_div_family(ref_pos, ref_pos, ref_pos, sk, fps)
    for name in ("fid_k", "fid_g"):
        m["fid"][name]["ground_truth"] = fid[name]["model"]
    for name in ("div_k", "div_g"):
        m["diversity"][name]["ground_truth"] = div[name]["model"]
    for name, v in _physical_family(refs, ref_pos).items():
        m["physical"][name]["ground_truth"] = v["model"]
    m["forecasting"]["real_p95_mps"], m["forecasting"]["real_p99_mps"] = (
        _forecast_family([], {}, settings.forecast_seed, refs)[0][k] for k in ("real_p95_mps", "real_p99_mps"))
    return res
