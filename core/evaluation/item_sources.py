"""Where the items of ``mofusion eval`` come from: a *split spec* or a folder.

- ``demo:eval`` / ``demo:train``: the demo corpus (:func:`core.data.corpus.build_demo_corpus`), its paired
  examples of that split (held out: the held-out song and the held-out clips);
- ``aistpp:test`` (``val``, ``train``): AIST++'s cross-modal split under ``data_root``, with its music;
- a folder: our motion ``.npz`` files (:mod:`core.io.npz`), each with meta ``audio`` (the song) and
  ``music_start`` (song time of frame 0, s), or with beats from a ``--beats`` JSON.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from core.evaluation.errors import EvaluationError
from core.evaluation.items import EvalItem
from core.features.audio import mel_window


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
