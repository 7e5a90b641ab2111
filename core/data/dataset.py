"""The training dataset: random windows of paired (or text-only) examples, with the aligned music crop.

Alignment contract (CONTRIBUTING): an example's ``mel`` starts at mel frame ``round(music_start * 31.25)`` of
its song, and the crop of motion frames ``[f, f + window)`` gets ``ceil(window * 31.25 / 30)`` mel frames from
song time ``music_start + f / 30``: exactly what ``mel_window(song_mel, music_start + f / 30, window)`` gives.
The corpus puts ``music_start`` on the mel grid, so this is row ``round(f * 31.25 / 30)`` of the example's
``mel`` (up to a one-frame difference at exact rounding ties).

Lengths: only examples with at least ``window`` frames are used, except looping clips (``loopable``), which
are tiled with :func:`core.data.augment.tile_loop` up to the window; shorter non-looping clips are left out
(``skipped`` lists them), since padding would teach the model frozen poses.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np
import torch

from core.data.augment import BODY_PARTS, mirror, rotate_y, scale_body, tile_loop
from core.data.labels import swap_sides
from core.features.audio import AUDIO_FPS, N_MELS, SILENCE_DB, mel_frames_for
from core.motion_repr import Normalizer, floor_offset, positions_to_features
from core.skeleton import SMPL22, Skeleton


class DatasetError(ValueError):
    """Examples that a training dataset cannot be built from."""


def mel_start_for(frame: int, motion_fps: float = 30.0) -> int:
    """First mel frame of a crop starting at motion frame ``frame``: ``round(frame * 31.25 / fps)``."""
    return int(round(frame * AUDIO_FPS / motion_fps))


@dataclass
class PairedExample:
    """One example: a motion on the music timeline (or alone), its music span and its captions.

    ``positions`` ``(N, 22, 3)`` float32 at ``fps``; frame 0 plays at song time ``music_start_seconds``.
    ``mel`` ``(La, 80)`` (the corpus stores ``ceil(N * 31.25 / 30) + 2`` frames) covers the span from mel frame ``round(music_start_seconds * 31.25)`` (``None`` for
    text-only examples). ``music_beats_in_span``: the song's beats inside the span, in seconds from frame 0.
    """

    positions: np.ndarray
    texts: list[str]
    clip_name: str
    song_id: str | None = None
    music_start_seconds: float = 0.0
    mel: np.ndarray | None = None
    music_beats_in_span: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mirrored: bool = False
    warp_stats: dict = field(default_factory=dict)
    fps: float = 30.0
    loopable: bool = False
    split: str = "train"
    rhythm: np.ndarray | None = None     # (T, TRACK_DIM) rhythm track on the example's frames (core.features.rhythm)

    def __post_init__(self):
        p = np.asarray(self.positions, dtype=np.float32)
        if p.ndim != 3 or p.shape[2] != 3:
            raise DatasetError(f"example {self.clip_name!r}: positions must be (frames, joints, 3), got {p.shape}")
        self.positions = p
        if self.mel is not None:
            mel = np.asarray(self.mel, dtype=np.float32)
            if mel.ndim != 2 or mel.shape[1] != N_MELS:
                raise DatasetError(f"example {self.clip_name!r}: mel must be (frames, {N_MELS}), got {mel.shape}")
            self.mel = mel
        self.music_beats_in_span = np.asarray(self.music_beats_in_span, dtype=np.float64)
        self.texts = list(self.texts)
        if self.rhythm is not None:
            from core.features.rhythm import TRACK_DIM
            r = np.asarray(self.rhythm, dtype=np.float32)
            if r.ndim != 2 or r.shape[1] != TRACK_DIM:
                raise DatasetError(f"example {self.clip_name!r}: rhythm must be (frames, {TRACK_DIM}), got {r.shape}")
            self.rhythm = r

    @property
    def has_music(self) -> bool:
        return self.mel is not None

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps


def recentre(positions: np.ndarray) -> np.ndarray:
    """Shift a window so that its first frame's root is at x = z = 0 (height kept)."""
    p = np.array(positions, dtype=np.float32, copy=True)
    p -= floor_offset(p[0, 0])
    return p


class MotionMusicDataset(torch.utils.data.Dataset):
    """Random ``window``-frame crops; item ``i`` is a crop of example ``i % len(examples)``.

    Each item is ``dict(motion=(window, 66) float32 features, root XZ recentred, *not* normalised;
    music=(La, 80) float32, zeros when the example has no music; text=str, "" when it has none;
    has_music, has_text, example, start)``; with a ``normalizer`` it also holds ``motion_normalized``.
    Crops, mirroring (probability ``mirror_p``, captions' left/right swapped) and caption choice are drawn from
    a Generator seeded by ``(rng_seed, epoch, index)``: the same item is the same crop in every worker, and
    ``set_epoch`` gives fresh crops per epoch. ``samples_per_epoch`` (default: one per example) sets ``len``.
    ``sampling="frames"`` draws the example of each item in proportion to its length instead.
    ``tempo_p`` / ``tempo_range``: tempo augmentation of crops with music (see ``_tempo``); with
    ``tempo_without_music`` of music-free crops too (a speed change: motion alone has no tempo to keep).
    ``rotate_p``: this share of the crops is turned about the vertical through its first frame's root by an angle
    drawn uniformly from [-pi, pi] (new headings). ``body_p``: this share gets another body (:func:`scale_body`):
    ``body_range`` of the height, and each body part a further ``1 +- part_jitter``. ``balance_by``: the
    ``warp_stats`` key whose groups ``style_balance`` evens out (``"style"``; ``"source"`` for a corpus of sources).
    """

    def __init__(self, examples, window: int = 240, normalizer: Normalizer | None = None, rng_seed: int = 0,
                 mirror_p: float = 0.0, skeleton: Skeleton = SMPL22, samples_per_epoch: int | None = None,
                 motion_fps: float = 30.0, tempo_p: float = 0.0, tempo_range: tuple[float, float] = (0.8, 1.25),
                 sampling: str = "uniform", style_balance: float = 0.0, rhythm: bool = False,
                 tempo_without_music: bool = False, rotate_p: float = 0.0, body_p: float = 0.0,
                 body_range: tuple[float, float] = (0.9, 1.1), part_jitter: float = 0.05, balance_by: str = "style"):
        if window < 8:
            raise DatasetError(f"window must be at least 8 frames (the U-Net halves it three times), got {window}")
        if not 0.0 <= mirror_p <= 1.0:
            raise DatasetError(f"mirror probability must be within [0, 1], got {mirror_p}")
        if not 0.0 <= tempo_p <= 1.0:
            raise DatasetError(f"tempo augmentation probability must be within [0, 1], got {tempo_p}")
        lo, hi = (float(v) for v in tempo_range)
        if not 0.25 <= lo <= 1.0 <= hi <= 4.0:
            raise DatasetError(f"tempo_range must be (low <= 1 <= high) within [0.25, 4], got {tempo_range}")
        self.tempo_p, self.tempo_range = float(tempo_p), (lo, hi)
        self.tempo_without_music = bool(tempo_without_music)
        for what, v in (("rotation", rotate_p), ("body", body_p)):
            if not 0.0 <= v <= 1.0:
                raise DatasetError(f"{what} augmentation probability must be within [0, 1], got {v}")
        blo, bhi = (float(v) for v in body_range)
        if not 0.5 <= blo <= 1.0 <= bhi <= 2.0:
            raise DatasetError(f"body_range must be (low <= 1 <= high) within [0.5, 2], got {body_range}")
        if not 0.0 <= part_jitter <= 0.3:
            raise DatasetError(f"part_jitter must be within [0, 0.3], got {part_jitter}")
        self.rotate_p, self.body_p = float(rotate_p), float(body_p)
        self.body_range, self.part_jitter = (blo, bhi), float(part_jitter)
        self.balance_by = str(balance_by)
        if sampling not in ("uniform", "frames"):
            raise DatasetError(f"sampling must be 'uniform' or 'frames', got {sampling!r}")
        self.sampling = sampling
        if not 0.0 <= style_balance <= 1.0:
            raise DatasetError(f"style_balance must be within [0, 1], got {style_balance}")
        self.style_balance = float(style_balance)
        self.rhythm = bool(rhythm)
        self.window = int(window)
        self.normalizer = normalizer
        self.rng_seed = int(rng_seed)
        self.mirror_p = float(mirror_p)
        self.skeleton = skeleton
        self.motion_fps = float(motion_fps)
        self.music_frames = mel_frames_for(self.window, motion_fps)
        self.epoch = 0
        self.items: list[PairedExample] = []
        self.positions: list[np.ndarray] = []
        self.skipped: list[str] = []
        for ex in examples:
            if abs(ex.fps - motion_fps) > 1e-6:
                raise DatasetError(f"example {ex.clip_name!r} is at {ex.fps} fps; the dataset expects {motion_fps}")
            if ex.n_frames >= self.window:
                pos = ex.positions
            elif ex.loopable and not ex.has_music:
                pos = tile_loop(ex.positions, self.window, skeleton)
            else:
                self.skipped.append(f"{ex.clip_name} ({ex.n_frames} frames < window {self.window})")
                continue
            self.items.append(ex)
            self.positions.append(pos)
        if self.rhythm:
            self._tracks = [_example_track(ex) for ex in self.items]
        if not self.items:
            longest = max((ex.n_frames for ex in examples), default=0)
            raise DatasetError(f"no example is long enough for a {self.window}-frame window "
                               f"(the longest has {longest} frames); use a shorter window")
        self.samples_per_epoch = int(samples_per_epoch or len(self.items))
        # "frames": an example is drawn in proportion to its length (every frame is as likely to be in a crop),
        # so a 90 s dance is not cropped as often as a 2 s clip; "uniform": item i is example i % len.
        self._cum_frames = np.cumsum(self._frame_weights()).astype(np.float64)

    def _frame_weights(self) -> np.ndarray:
        """Each example's share of the crops under ``sampling="frames"``: its length, and with ``style_balance``
        b > 0 the examples of each style (``warp_stats["style"]``) together get a share in proportion to the
        style's frames to the power 1 - b (b = 0.5: the square root), so that a style with a tenth of the frames
        is seen a third as often, not a tenth; examples without a style keep their share."""
        frames = np.array([p.shape[0] for p in self.positions], dtype=np.float64)
        styles = [ex.warp_stats.get(self.balance_by) for ex in self.items]
        if not self.style_balance or len({s for s in styles if s}) < 2:
            return frames
        styled = np.array([s is not None for s in styles])
        total = frames[styled].sum()
        per_style = {s: frames[[t == s for t in styles]].sum() for s in set(styles) if s}
        share = {s: f ** (1.0 - self.style_balance) for s, f in per_style.items()}
        norm = sum(share.values())
        w = frames.copy()
        for i, s in enumerate(styles):
            if s:
                w[i] = frames[i] / per_style[s] * share[s] / norm * total
        return w

    def _tempo(self, rng: np.random.Generator, ex: PairedExample, n_frames: int) -> float:
        """The playback rate of this crop: 1, or (with probability ``tempo_p``, for examples with music) a rate
        drawn log-uniformly from ``tempo_range`` that the example is long enough for. Song and motion are then
        sped up together, so the music's tempo is what tells the model the step rate."""
        if not (self.tempo_p and (ex.has_music or self.tempo_without_music)) or rng.random() >= self.tempo_p:
            return 1.0
        lo, hi = self.tempo_range
        hi = min(hi, (n_frames - 1) / max(self.window - 1, 1))
        if hi <= lo:
            return 1.0
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    def _reshape(self, rng: np.random.Generator, crop: np.ndarray) -> np.ndarray:
        """The crop turned to a new heading and given another body, each with its probability. The draws are
        made whether or not an augmentation applies (and only when it is enabled), so switching one on or off
        leaves every other choice of the item as it was."""
        if self.rotate_p:
            turn, angle = rng.random() < self.rotate_p, float(rng.uniform(-np.pi, np.pi))
            if turn:
                crop = rotate_y(crop, angle)
        if self.body_p:
            reshape = rng.random() < self.body_p
            height = float(np.exp(rng.uniform(*np.log(self.body_range))))
            parts = {k: float(rng.uniform(1 - self.part_jitter, 1 + self.part_jitter)) for k in BODY_PARTS}
            if reshape:
                crop = scale_body(crop, height, parts, self.skeleton)
        return crop

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.samples_per_epoch

    def __getitem__(self, index: int) -> dict:
        if not 0 <= index < len(self):
            raise IndexError(f"dataset index {index} out of range 0..{len(self) - 1}")
        rng = np.random.default_rng([self.rng_seed, self.epoch, index])
        if self.sampling == "frames":
            k = int(np.searchsorted(self._cum_frames, rng.uniform(0.0, self._cum_frames[-1]), side="right"))
            k = min(k, len(self.items) - 1)
        else:
            k = index % len(self.items)
        ex, pos = self.items[k], self.positions[k]
        rate = self._tempo(rng, ex, pos.shape[0])
        if rate == 1.0:
            start = int(rng.integers(0, pos.shape[0] - self.window + 1))
            crop = pos[start:start + self.window]
        else:
            span = int(np.ceil((self.window - 1) * rate)) + 1
            start = int(rng.integers(0, pos.shape[0] - span + 1))
            crop = _resample_frames(pos, start + np.arange(self.window) * rate)
        mirrored = rng.random() < self.mirror_p
        if mirrored:
            crop = mirror(crop, self.skeleton)
        crop = self._reshape(rng, crop)
        feats = positions_to_features(recentre(crop)).astype(np.float32)
        if ex.has_music and rate == 1.0:
            music = crop_mel(ex.mel, start, self.window, self.motion_fps, ex.music_start_seconds)
        elif ex.has_music:
            music = stretched_mel(ex.mel, start, self.window, rate, self.motion_fps)
        else:
            music = np.zeros((self.music_frames, N_MELS), dtype=np.float32)
        text = ex.texts[int(rng.integers(len(ex.texts)))] if ex.texts else ""
        if mirrored:
            text = swap_sides(text)
        item = {"motion": torch.from_numpy(feats), "music": torch.from_numpy(music), "text": text,
                "has_music": ex.has_music, "has_text": bool(text), "example": k, "start": start, "tempo": rate}
        if self.rhythm:
            from core.features.rhythm import RHYTHM_DIM, rhythm_window
            track = self._tracks[k]
            item["rhythm"] = torch.from_numpy(
                rhythm_window(track, start / self.motion_fps, self.window, self.motion_fps, rate, self.motion_fps)
                if track is not None else np.zeros((self.window, RHYTHM_DIM), np.float32))
        if self.normalizer is not None:
            item["motion_normalized"] = torch.from_numpy(self.normalizer.normalize(feats).astype(np.float32))
        return item


def _example_track(ex: PairedExample) -> np.ndarray | None:
    """The example's rhythm track: its own (made from the song's audio by the corpus), or, for an example with
    music but no track, one made from its mel and beats (no audio: the chroma columns stay zero)."""
    if ex.rhythm is not None or not ex.has_music:
        return ex.rhythm
    from core.features.rhythm import CHROMA, track_from_mel
    track = track_from_mel(ex.mel, ex.music_beats_in_span, ex.n_frames / ex.fps, ex.fps)
    track[:, CHROMA] = 0.0
    return track


def _resample_frames(pos: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Positions at fractional frame indices (linear interpolation between neighbouring frames)."""
    i0 = np.clip(np.floor(frames).astype(int), 0, pos.shape[0] - 1)
    i1 = np.minimum(i0 + 1, pos.shape[0] - 1)
    w = (frames - i0)[:, None, None].astype(np.float32)
    return (1 - w) * pos[i0] + w * pos[i1]


def stretched_mel(mel: np.ndarray, start_frame: int, window: int, rate: float, motion_fps: float = 30.0) -> np.ndarray:
    """The mel frames of a crop played ``rate`` times as fast: the song's mel from the crop's start, read ``rate``
    frames per output frame (linear interpolation along time; a time stretch keeps the pitch, and so the bands).
    The example's ``mel`` starts on the mel grid, so its row ``start * 31.25 / fps`` is the crop's start."""
    la = mel_frames_for(window, motion_fps)
    pos = start_frame * AUDIO_FPS / motion_fps + np.arange(la) * rate
    out = np.full((la, N_MELS), SILENCE_DB, dtype=np.float32)
    inside = pos <= mel.shape[0] - 1
    p = pos[inside]
    i0 = np.floor(p).astype(int)
    i1 = np.minimum(i0 + 1, mel.shape[0] - 1)
    w = (p - i0)[:, None].astype(np.float32)
    out[inside] = (1 - w) * mel[i0] + w * mel[i1]
    return out


def crop_mel(mel: np.ndarray, start_frame: int, window: int, motion_fps: float = 30.0,
             music_start_seconds: float = 0.0) -> np.ndarray:
    """The example's mel frames aligned with motion frames ``[start_frame, start_frame + window)``.

    The crop starts at song time ``s = music_start + f / fps``, i.e. at song mel frame ``round(s * 31.25)``
    (CONTRIBUTING's contract, as ``core.features.audio.mel_window``), which is row
    ``round(s * 31.25) - round(music_start * 31.25)`` of the example's ``mel``; for an example starting at 0
    (or on the mel grid, away from rounding ties) that is ``round(f * 31.25 / fps)``. Padded with silence.
    """
    la = mel_frames_for(window, motion_fps)
    m0 = (int(round((music_start_seconds + start_frame / motion_fps) * AUDIO_FPS))
          - int(round(music_start_seconds * AUDIO_FPS)))
    out = np.full((la, N_MELS), SILENCE_DB, dtype=np.float32)
    piece = mel[max(m0, 0):max(m0, 0) + la]
    out[:len(piece)] = piece
    return out


# --- batching ---------------------------------------------------------------------------------------------
_TEXT_CACHES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_TEXT_CACHES_BY_ID: dict[int, tuple[object, dict]] = {}


def _cache_for(encoder) -> dict:
    try:
        return _TEXT_CACHES.setdefault(encoder, {})
    except TypeError:  # not weak-referenceable: keep it alive beside its cache
        return _TEXT_CACHES_BY_ID.setdefault(id(encoder), (encoder, {}))[1]


def encode_texts(texts: list[str], text_encoder) -> tuple[torch.Tensor, torch.Tensor]:
    """``(B, Lt, D)`` token embeddings and ``(B, Lt)`` bool mask, each distinct string encoded once per encoder.

    An empty string (no caption) gets a zero embedding whose mask keeps only its first position, so attention
    stays finite; ``has_text`` tells the model to drop that row.
    """
    cache = _cache_for(text_encoder)
    uncached = sorted({t for t in texts if t and t not in cache})
    if uncached:
        emb, mask = text_encoder.encode(uncached)
        emb = torch.as_tensor(emb, dtype=torch.float32)
        mask = torch.as_tensor(mask, dtype=torch.bool)
        if emb.ndim != 3 or mask.shape != emb.shape[:2] or emb.shape[0] != len(uncached):
            raise DatasetError(f"text encoder returned embeddings {tuple(emb.shape)} and mask {tuple(mask.shape)}; "
                               f"expected ({len(uncached)}, L, D) and ({len(uncached)}, L)")
        for i, t in enumerate(uncached):
            cache[t] = emb[i][mask[i]].clone()
    dims = {v.shape[-1] for v in cache.values()}
    if len(dims) > 1:
        raise DatasetError(f"text encoder returned embeddings of different widths {sorted(dims)}")
    dim = dims.pop() if dims else 384
    rows = [cache[t] if t else torch.zeros(1, dim) for t in texts]
    lt = max(r.shape[0] for r in rows)
    out = torch.zeros(len(texts), lt, dim)
    m = torch.zeros(len(texts), lt, dtype=torch.bool)
    for i, r in enumerate(rows):
        out[i, :r.shape[0]] = r
        m[i, :r.shape[0]] = True
    return out, m


def collate(batch: list[dict], text_encoder=None) -> dict:
    """Stack dataset items into the training batch.

    ``motion (B, N, 66)``, ``music (B, La, 80)``, ``has_music``/``has_text`` ``(B,)`` bool, ``texts`` (the
    strings); with a ``text_encoder`` (``.encode(list[str]) -> (emb, mask)``) also ``text (B, Lt, 384)`` and
    ``text_mask (B, Lt)``. Use ``functools.partial(collate, text_encoder=enc)`` as a DataLoader's collate_fn.
    """
    if not batch:
        raise DatasetError("cannot collate an empty batch")
    out = {
        "motion": torch.stack([b["motion"] for b in batch]),
        "music": torch.stack([b["music"] for b in batch]),
        "has_music": torch.tensor([bool(b["has_music"]) for b in batch], dtype=torch.bool),
        "has_text": torch.tensor([bool(b["has_text"]) for b in batch], dtype=torch.bool),
        "texts": [b["text"] for b in batch],
    }
    if "rhythm" in batch[0]:
        out["rhythm"] = torch.stack([b["rhythm"] for b in batch])
    if "motion_normalized" in batch[0]:
        out["motion_normalized"] = torch.stack([b["motion_normalized"] for b in batch])
    if text_encoder is not None:
        out["text"], out["text_mask"] = encode_texts(out["texts"], text_encoder)
    return out


def fit_normalizer(examples, window: int = 240, include_mirror: bool = False,
                   skeleton: Skeleton = SMPL22, root_scale: float | None = None,
                   joint_scale: float | None = None) -> Normalizer:
    """Feature statistics over recentred windows, as the dataset produces them.

    Each example is cut into consecutive ``window``-frame pieces (a shorter example is one piece), each
    recentred on its first frame's root, so the root channels see the displacements a crop can have.
    ``root_scale`` (metres) replaces the std of the root's horizontal channels (x, z): their normalised
    values then spread wider than N(0, 1), and a given normalised error is that many times fewer metres.
    ``joint_scale`` (metres) replaces the std of every root-relative channel: one error budget for all joints.
    """
    for name, v in (("root_scale", root_scale), ("joint_scale", joint_scale)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise DatasetError(f"{name} must be a positive number of metres, got {v!r}")
    feats = []
    for ex in examples:
        variants = [ex.positions] + ([mirror(ex.positions, skeleton)] if include_mirror else [])
        for pos in variants:
            for s in range(0, max(pos.shape[0] - window, 0) + 1, window):
                feats.append(positions_to_features(recentre(pos[s:s + window])))
    if not feats:
        raise DatasetError("cannot fit a normaliser: no examples")
    norm = Normalizer.fit(np.concatenate(feats, axis=0))
    std = norm.std.copy()
    if root_scale is not None:
        std[[0, 2]] = root_scale
    if joint_scale is not None:
        std[3:] = joint_scale
    return Normalizer(norm.mean, std)
