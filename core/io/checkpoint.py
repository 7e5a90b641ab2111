"""Checkpoints: safetensors weights + a JSON config (+ an optional model card), never pickle.

On disk a checkpoint is a folder::

    my-model/
      model.safetensors   the weights (safetensors cannot run code when loaded)
      config.json         {"format": "mofusion-checkpoint", "format_version": 1, "model": ..., ...}
      MODEL_CARD.md       optional: what the model was trained on, its limits, its license

``load_checkpoint`` also accepts the path of a ``.safetensors`` file whose config sits beside it as
``<stem>.json`` or ``config.json``. Pickle files (``.pt``, ``.pth``, ``.ckpt``, ``torch.save`` output) are
refused by extension *and* by their first bytes, and ``torch.load`` is never called: unpickling a
downloaded file can run arbitrary code.

Config layout (top-level keys)::

    format, format_version             written by save_checkpoint
    model, schedule, skeleton, fps,    required
    conditioning, normalization
    training, data_card                optional
"""
from __future__ import annotations

import json
import math
import os
import shutil
import struct
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.io.atomic import WriteError, _fsync_dir, atomic_write_many
from core.io.plain_json import json_safe
from core.limits import (
    CHECKPOINT_BYTES,
    CHECKPOINT_TENSORS,
    MODEL_CARD_BYTES,
    SAFETENSORS_HEADER_BYTES,
    check_declared,
    check_file_size,
    check_regular_file,
)
from core.regular_files import parse_json, read_json
from core.skeleton import Skeleton

FORMAT_NAME = "mofusion-checkpoint"
FORMAT_VERSION = 1
WEIGHTS_NAME = "model.safetensors"
CONFIG_NAME = "config.json"
CARD_NAME = "MODEL_CARD.md"
REQUIRED_KEYS = ("model", "schedule", "skeleton", "fps", "conditioning", "normalization")
OPTIONAL_KEYS = ("format", "format_version", "training", "data_card")
PICKLE_SUFFIXES = (".pt", ".pth", ".ckpt", ".pkl", ".pickle", ".bin", ".tar")
_PICKLE_MESSAGE = "is a pickle file; MoFusion only loads safetensors checkpoints, which cannot run code"


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded or saved; the message says what is wrong with it."""


# --- pickle detection ---------------------------------------------------------------------------

def _looks_like_pickle(head: bytes) -> bool:
    """True for pickle streams (protocol 2+ starts with 0x80) and torch.save zips (PK header)."""
    if len(head) >= 2 and head[0] == 0x80 and 2 <= head[1] <= 5:
        return True
    # torch.save's default format is a zip holding data.pkl; safetensors never starts with "PK".
    return head[:4] == b"PK\x03\x04"


def _refuse_pickle(path: Path) -> None:
    if path.suffix.lower() in PICKLE_SUFFIXES:
        raise CheckpointError(f"{path} {_PICKLE_MESSAGE}")
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise CheckpointError(f"cannot read {path}: {e.strerror or e}") from None
    if _looks_like_pickle(head):
        raise CheckpointError(f"{path} {_PICKLE_MESSAGE}")


# --- locating the files -------------------------------------------------------------------------

def _resolve(path: str | os.PathLike) -> tuple[Path, Path, Path | None]:
    """Return (weights, config, card or None) for a checkpoint folder or a .safetensors file."""
    p = Path(path)
    if not p.exists():
        raise CheckpointError(f"checkpoint {p} does not exist")
    if p.is_dir():
        weights = p / WEIGHTS_NAME
        if not weights.exists():
            pickles = sorted(q.name for q in p.iterdir() if q.suffix.lower() in PICKLE_SUFFIXES)
            if pickles:
                raise CheckpointError(f"{p / pickles[0]} {_PICKLE_MESSAGE}")
            others = sorted(q.name for q in p.glob("*.safetensors"))
            if len(others) == 1:
                weights = p / others[0]
            else:
                raise CheckpointError(f"checkpoint folder {p} has no {WEIGHTS_NAME}")
        config = p / CONFIG_NAME
        if not config.exists():
            raise CheckpointError(f"checkpoint folder {p} has no {CONFIG_NAME} beside its weights")
        folder = p
    else:
        check_regular_file(p, str(p), CheckpointError)
        _refuse_pickle(p)
        if p.suffix.lower() != ".safetensors":
            raise CheckpointError(f"{p} is not a checkpoint: give a checkpoint folder or a .safetensors file")
        weights, folder = p, p.parent
        for candidate in (p.with_suffix(".json"), folder / CONFIG_NAME):
            if candidate.exists():
                config = candidate
                break
        else:
            raise CheckpointError(f"no config found for {p}: expected {p.with_suffix('.json').name} or "
                                  f"{CONFIG_NAME} in {folder}")
    card = folder / CARD_NAME
    found = (weights, config) + ((card,) if card.exists() else ())
    for f in found:      # a FIFO or a device in a checkpoint's place is refused before anything opens it
        check_regular_file(f, str(f), CheckpointError)
    return weights, config, card if card in found else None


# --- config validation --------------------------------------------------------------------------

def validate_config(config: dict, where: str = "config") -> dict:
    """Check the top-level layout of a checkpoint config; returns it unchanged or raises CheckpointError."""
    if not isinstance(config, dict):
        raise CheckpointError(f"{where} must be a JSON object, not {type(config).__name__}")
    fmt = config.get("format", FORMAT_NAME)
    if fmt != FORMAT_NAME:
        raise CheckpointError(f"{where} is not a MoFusion checkpoint config (format {fmt!r}, expected {FORMAT_NAME!r})")
    version = config.get("format_version", FORMAT_VERSION)
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise CheckpointError(f"{where} has an invalid format_version {version!r}; expected a whole number >= 1")
    if version > FORMAT_VERSION:
        raise CheckpointError(f"{where} was written by a newer MoFusion (format {version}); this version reads up "
                              f"to {FORMAT_VERSION}: upgrade MoFusion Studio to load it")
    missing = [k for k in REQUIRED_KEYS if k not in config]
    unknown = sorted(k for k in config if k not in REQUIRED_KEYS and k not in OPTIONAL_KEYS)
    problems = []
    if missing:
        problems.append("missing " + ", ".join(missing))
    if unknown:
        problems.append("unknown keys " + ", ".join(unknown) + " (allowed: "
                        + ", ".join(REQUIRED_KEYS + OPTIONAL_KEYS) + ")")
    if problems:
        raise CheckpointError(f"{where} is incomplete or malformed: " + "; ".join(problems))
    for key in ("model", "schedule", "skeleton", "conditioning", "normalization"):
        if not isinstance(config[key], dict):
            raise CheckpointError(f"{where}: {key!r} must be a JSON object, not {type(config[key]).__name__}")
    fps = config["fps"]
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise CheckpointError(f"{where}: fps must be a positive number, not {fps!r}")
    try:
        Skeleton.from_dict(config["skeleton"])
    except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as e:
        raise CheckpointError(f"{where}: the skeleton is invalid: {e}") from None
    norm = config["normalization"]
    for k in ("mean", "std"):
        if k not in norm:
            raise CheckpointError(f"{where}: normalization lacks {k!r}")
    try:
        mean = np.asarray(norm["mean"], dtype=np.float64)
        std = np.asarray(norm["std"], dtype=np.float64)
    except (ValueError, TypeError, OverflowError, RecursionError):
        raise CheckpointError(f"{where}: normalization mean/std must be lists of numbers") from None
    if mean.ndim != 1 or mean.shape != std.shape:
        raise CheckpointError(f"{where}: normalization mean {mean.shape} and std {std.shape} must be lists of equal length")
    return config


# --- the typed config -------------------------------------------------------------------------

def _known(part, kind) -> dict:
    """The fields of ``kind`` that a config's ``part`` names (a part that is not an object names none)."""
    return {k: v for k, v in part.items() if k in kind.__dataclass_fields__} if isinstance(part, dict) else {}


@dataclass(frozen=True)
class MusicConfig:
    """The log-Mel the model was trained on (``conditioning.music``)."""

    sample_rate: int = 16000
    n_mels: int = 80
    hop_length: int = 512
    fmin: float = 0.0
    fmax: float = 8000.0


@dataclass(frozen=True)
class TextConfig:
    """The text encoder the model was trained with (``conditioning.text``)."""

    encoder: str = "all-MiniLM-L6-v2"
    dim: int = 0


@dataclass(frozen=True)
class CheckpointConfig:
    """What a checkpoint's ``conditioning`` says, read once: the rest of the code asks this, never the dict.

    Reading is as lenient as the reads of the dict it replaced: a missing part is absent (no music, no styles)
    or its default (the window, a part's unnamed fields), so every checkpoint that loaded before still loads."""

    window: int = 240                                     # training crop length, frames
    music: MusicConfig | None = None                      # None: the model hears no music
    text: TextConfig | None = None                        # None: the model reads no text
    styles: tuple[str, ...] = ()                          # the style menu's entries (empty: none)
    prompts: Mapping[str, str] = field(default_factory=dict)        # each style's training prompt ("a waltz")
    style_tempo: Mapping[str, float] = field(default_factory=dict)  # each style's median tempo (BPM), "all"

    @classmethod
    def from_dict(cls, config: dict | None) -> CheckpointConfig:
        """The typed view of a checkpoint's whole config (``load_checkpoint``'s, or ``{}``)."""
        cond = (config or {}).get("conditioning") or {}
        music, text, styles = cond.get("music"), cond.get("text"), cond.get("styles") or ()
        return cls(window=int(cond.get("window", 240)),
                   music=MusicConfig(**_known(music, MusicConfig)) if music else None,
                   text=TextConfig(**_known(text, TextConfig)) if text else None,
                   styles=tuple(str(s) for s in (list(styles) if isinstance(styles, dict) else styles)
                                if isinstance(s, str) and s.strip()),
                   prompts=dict(styles) if isinstance(styles, dict) else {},
                   style_tempo=dict(cond.get("style_tempo") or {}))

    @property
    def text_encoder(self) -> str:
        return self.text.encoder if self.text is not None else TextConfig.encoder

    @property
    def tempo_lock_available(self) -> bool:
        """Whether the model can dance tempo-locked: it hears music and knows its styles' tempi."""
        return self.music is not None and "all" in self.style_tempo

    def prompt_of(self, style: str | None) -> str | None:
        """The prompt the model was trained with for a style's name ("waltz" -> "a waltz"), or None."""
        key = (style or "").strip().lower()
        return str(self.prompts[key]) if key in self.prompts else None

    def as_prompt(self, text: str | None) -> str:
        """A style's name as the prompt the model was trained with ("waltz" -> "a waltz"); other text as it is."""
        prompt = self.prompt_of(text)
        return prompt if prompt is not None else (text or "").strip()

    def style_of(self, text: str | None) -> str | None:
        """The training style a prompt names (the style menu's prompts, e.g. "a waltz", or the style's name as a
        word), or None; only a style whose tempo the checkpoint knows."""
        words = (text or "").lower()
        for style, prompt in self.prompts.items():
            if style in self.style_tempo and (str(prompt).lower() in words
                                              or style.lower() in words.replace(",", " ").split()):
                return style
        return None


# --- safetensors parsing ------------------------------------------------------------------------

_DTYPE_SIZES = {"F64": 8, "F32": 4, "F16": 2, "BF16": 2, "I64": 8, "I32": 4, "I16": 2, "I8": 1, "U8": 1,
                "BOOL": 1, "U16": 2, "U32": 4, "U64": 8, "F8_E4M3": 1, "F8_E5M2": 1}


def _read_safetensors(path: Path) -> bytes:
    """The weights file's bytes, its framing checked first from the header alone (so a refusal never reads
    the tensors): sizes against :mod:`core.limits`, every tensor's offsets against the real file size."""
    def fail(m):
        return CheckpointError(f"{path}: {m}")
    size = check_file_size(path, CHECKPOINT_BYTES, "the weights file", fail)
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            if len(head) < 8:
                raise CheckpointError(f"{path} is truncated or not a safetensors file ({len(head)} bytes)")
            (n,) = struct.unpack("<Q", head)
            if n > size - 8:
                raise CheckpointError(f"{path} is truncated or corrupt: its header claims {n} bytes but the file "
                                      f"has {size - 8} after the length field")
            check_declared(n, SAFETENSORS_HEADER_BYTES, "its header length", fail, "bytes")
            header_bytes = f.read(n)
            _check_safetensors_header(header_bytes, size - 8 - n, path)
            f.seek(0)
            data = f.read()
    except OSError as e:
        raise CheckpointError(f"cannot read {path}: {e.strerror or e}") from None
    if len(data) != size:
        raise CheckpointError(f"{path} changed while it was read")
    return data


def _is_count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _check_safetensors_header(raw: bytes, body: int, path: Path) -> None:
    def fail(m):
        return CheckpointError(f"{path} is corrupt or not a safetensors file: {m}")
    header = parse_json(raw, "its header", fail)
    if not isinstance(header, dict):
        raise CheckpointError(f"{path} is corrupt: its header is not a JSON object")
    check_declared(len(header), CHECKPOINT_TENSORS + 1, f"{path}: the number of tensors", CheckpointError)
    end_max = 0
    for name, info in header.items():
        if name == "__metadata__":
            continue
        try:
            dtype, shape, (start, end) = info["dtype"], info["shape"], info["data_offsets"]
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"{path} is corrupt: the entry for tensor {name!r} is malformed") from None
        if not (isinstance(shape, list) and all(_is_count(d) for d in shape) and _is_count(start)
                and _is_count(end) and start <= end):
            raise CheckpointError(f"{path} is corrupt: the entry for tensor {name!r} is malformed")
        count = math.prod(shape)
        if end > body:
            raise CheckpointError(f"{path} is truncated: tensor {name!r} needs bytes up to {end} but the data "
                                  f"section has only {body}")
        size = _DTYPE_SIZES.get(dtype) if isinstance(dtype, str) else None
        if size is not None and end - start != count * size:
            raise CheckpointError(f"{path} is corrupt: tensor {name!r} of shape {tuple(shape)} {dtype} should take "
                                  f"{count * size} bytes, not {end - start}")
        end_max = max(end_max, end)
    if end_max != body:
        raise CheckpointError(f"{path} is corrupt: {body - end_max} unexplained bytes after the last tensor")


# --- public API ---------------------------------------------------------------------------------

def load_checkpoint(path: str | os.PathLike):
    """Load ``(state_dict, config, card_markdown or None)`` from a checkpoint folder or .safetensors file.

    Raises :class:`CheckpointError` naming the problem (pickle file, truncated weights, config not
    JSON, config from a newer format, missing or unknown config keys).
    """
    from safetensors import SafetensorError
    from safetensors.torch import load as st_load

    weights, data, config, card = _read_parts(path)
    try:
        state = st_load(data)
    except (SafetensorError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{weights} is corrupt: {e}") from None
    return state, config, card


def load_checkpoint_config(path: str | os.PathLike) -> tuple[dict, str | None]:
    """``(config, card_markdown or None)`` with the same checks as :func:`load_checkpoint` (the weights file's
    framing included), without importing torch or building tensors: ``mofusion info`` answers in a blink."""
    _, _, config, card = _read_parts(path)
    return config, card


def _read_parts(path) -> tuple[Path, bytes, dict, str | None]:
    """(weights path, weights bytes with checked framing, validated config, card or None)."""
    weights, config_path, card_path = _resolve(path)
    _refuse_pickle(weights)
    config = read_json(config_path, str(config_path), CheckpointError)
    validate_config(config, where=str(config_path))

    data = _read_safetensors(weights)

    card = None
    if card_path is not None:
        check_file_size(card_path, MODEL_CARD_BYTES, str(card_path), CheckpointError)
        try:
            card = card_path.read_text(encoding="utf-8", errors="replace")
        except OSError as e:
            raise CheckpointError(f"cannot read {card_path}: {e.strerror or e}") from None
    return weights, data, config, card


def _prepare_state(state_dict) -> dict:
    import torch

    out, seen = {}, {}
    for name, value in state_dict.items():
        if not isinstance(name, str):
            raise CheckpointError(f"state_dict key {name!r} is not a string")
        t = value if isinstance(value, torch.Tensor) else torch.as_tensor(np.asarray(value))
        t = t.detach().cpu().contiguous()
        # safetensors refuses tensors that share memory (tied weights): store each one separately.
        key = (t.untyped_storage().data_ptr(), t.storage_offset()) if t.numel() else None
        if key is not None and key in seen:
            t = t.clone()
        elif key is not None:
            seen[key] = name
        out[name] = t
    return out


def save_checkpoint(folder: str | os.PathLike, state_dict, config: dict, card_markdown: str | None = None) -> Path:
    """Write ``folder/model.safetensors``, ``folder/config.json`` (+ ``MODEL_CARD.md``) atomically.

    ``config`` gets ``"format"`` and ``"format_version"``; it is validated first, so a checkpoint
    that cannot be loaded back is never written. A new folder appears complete or not at all (it is
    built under a temporary name and renamed); in an existing folder every file is replaced
    atomically, the config last. Returns the folder.
    """
    from safetensors.torch import save as st_save

    folder = Path(folder)
    cfg = dict(config)
    cfg["format"] = FORMAT_NAME
    cfg["format_version"] = FORMAT_VERSION
    try:
        cfg = json.loads(json.dumps(json_safe(cfg, what="the config"), allow_nan=False))
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"the checkpoint config cannot be stored as JSON: {e}") from None
    validate_config(cfg, where="the checkpoint config")
    weights = st_save(_prepare_state(state_dict), metadata={"format": FORMAT_NAME})
    config_text = json.dumps(cfg, indent=2) + "\n"

    if folder.exists() and not folder.is_dir():
        raise CheckpointError(f"cannot save a checkpoint to {folder}: it is a file, not a folder")
    if not folder.exists():
        if not folder.parent.is_dir():
            raise CheckpointError(f"cannot save a checkpoint to {folder}: the folder {folder.parent} does not exist")
        try:
            temp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=folder.parent))
        except OSError as e:
            raise CheckpointError(str(WriteError(folder, e))) from e
        try:
            _write_files(temp, weights, config_text, card_markdown)
            os.replace(temp, folder)
            _fsync_dir(folder.parent)
        except OSError as e:
            shutil.rmtree(temp, ignore_errors=True)
            raise CheckpointError(str(e if isinstance(e, WriteError) else WriteError(folder, e))) from e
        except BaseException:
            shutil.rmtree(temp, ignore_errors=True)
            raise
    else:
        try:
            _write_files(folder, weights, config_text, card_markdown)
        except WriteError as e:
            raise CheckpointError(f"{e} (the checkpoint in {folder} is unchanged)") from e
        stale_card = folder / CARD_NAME
        if card_markdown is None and stale_card.exists():
            # A card left from earlier weights would describe the wrong model.
            stale_card.unlink()
    return folder


def _write_files(folder: Path, weights: bytes, config_text: str, card: str | None) -> None:
    # one save: all files are written before any replaces its previous version (the config last)
    files = {folder / WEIGHTS_NAME: weights}
    if card is not None:
        files[folder / CARD_NAME] = card.encode("utf-8")
    files[folder / CONFIG_NAME] = config_text.encode("utf-8")
    atomic_write_many(files)


def _fit_problems(expected: dict, state_dict) -> str | None:
    missing = [k for k in expected if k not in state_dict]
    unexpected = [k for k in state_dict if k not in expected]
    mismatched = [f"{k}: checkpoint {tuple(state_dict[k].shape)} vs model {tuple(expected[k].shape)}"
                  for k in expected if k in state_dict and tuple(state_dict[k].shape) != tuple(expected[k].shape)]
    if not (missing or unexpected or mismatched):
        return None
    lines = ["the checkpoint does not fit this model:"]
    if missing:
        lines.append(f"  missing from the checkpoint ({len(missing)}): " + ", ".join(missing))
    if unexpected:
        lines.append(f"  not in the model ({len(unexpected)}): " + ", ".join(unexpected))
    if mismatched:
        lines.append(f"  shape mismatches ({len(mismatched)}): " + "; ".join(mismatched))
    return "\n".join(lines)


def load_state_strict(module, state_dict) -> object:
    """Load ``state_dict`` into ``module`` after checking that keys and shapes agree exactly.

    Raises :class:`CheckpointError` listing every missing key, unexpected key and shape mismatch
    (``down0.res.conv1.weight: checkpoint (64, 66, 5) vs model (32, 66, 5)``) before touching the
    module. Returns the module.
    """
    problems = _fit_problems(module.state_dict(), state_dict)
    if problems:
        raise CheckpointError(problems)
    module.load_state_dict(state_dict, strict=True)
    return module


class _ModelTooLarge(Exception):
    pass


def build_model_checked(factory, state_dict, where: str = "the checkpoint"):
    """``factory()`` loaded with ``state_dict``, refusing a config that declares a larger model than the
    weights hold before the excess is allocated or initialised.

    While ``factory`` builds the model (in this thread), every parameter and persistent buffer is counted as
    it is registered, before it is initialised; past the number of values the checkpoint holds the build
    stops. A config that cannot build a model at all is refused too. Both as :class:`CheckpointError`.
    """
    import threading

    from torch import nn

    budget = sum(int(t.numel()) for t in state_dict.values())
    me, seen = threading.get_ident(), [0]
    register_parameter, register_buffer = nn.Module.register_parameter, nn.Module.register_buffer

    def count(t) -> None:
        if t is not None and threading.get_ident() == me:
            seen[0] += int(t.numel())
            if seen[0] > budget:
                raise _ModelTooLarge

    def counted_parameter(self, name, param):
        count(param)
        return register_parameter(self, name, param)

    def counted_buffer(self, name, tensor, persistent=True):
        if persistent:
            count(tensor)
        return register_buffer(self, name, tensor, persistent)

    nn.Module.register_parameter, nn.Module.register_buffer = counted_parameter, counted_buffer
    try:
        model = factory()
    except _ModelTooLarge:
        raise CheckpointError(f"{where}: its config describes a model larger than its weights (more than "
                              f"{budget:,} values): the config does not belong to these weights") from None
    except Exception as e:  # noqa: BLE001 - any failure to build from the config means a bad config
        raise CheckpointError(f"{where}: its model config cannot build a model ({type(e).__name__}: "
                              f"{str(e)[:200]})") from None
    finally:
        nn.Module.register_parameter, nn.Module.register_buffer = register_parameter, register_buffer
    problems = _fit_problems(model.state_dict(), state_dict)
    if problems:
        raise CheckpointError(f"{where}: {problems}")
    return load_state_strict(model, state_dict)
