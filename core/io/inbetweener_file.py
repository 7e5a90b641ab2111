"""The in-betweener's files inside a model folder: ``inbetweener.safetensors`` (weights) and
``inbetweener.json`` (its hyper-parameters, the normaliser it was trained with, how it was trained and what it
measured). A model folder without them in-betweens with the diffusion model alone, as before."""
from __future__ import annotations

import json
import os
from pathlib import Path

from core.io.checkpoint import CheckpointError

WEIGHTS = "inbetweener.safetensors"
CONFIG = "inbetweener.json"
FORMAT = "mofusion-inbetweener"
FORMAT_VERSION = 1


def inbetweener_paths(model_folder: str | os.PathLike) -> tuple[Path, Path]:
    folder = Path(model_folder)
    if folder.suffix == ".safetensors":
        folder = folder.parent
    return folder / WEIGHTS, folder / CONFIG


def has_inbetweener(model_folder: str | os.PathLike) -> bool:
    w, c = inbetweener_paths(model_folder)
    return w.is_file() and c.is_file()


def save_inbetweener(model_folder: str | os.PathLike, state_dict: dict, config: dict) -> Path:
    """Write both files atomically (temp files, then rename; the JSON last)."""
    from safetensors.torch import save_file
    w, c = inbetweener_paths(model_folder)
    w.parent.mkdir(parents=True, exist_ok=True)
    body = {"format": FORMAT, "format_version": FORMAT_VERSION, **config}
    tmp_w, tmp_c = w.with_suffix(".safetensors.tmp"), c.with_suffix(".json.tmp")
    save_file({k: v.detach().cpu().contiguous() for k, v in state_dict.items()}, str(tmp_w))
    tmp_c.write_text(json.dumps(body, indent=2))
    os.replace(tmp_w, w)
    os.replace(tmp_c, c)
    return w


def load_inbetweener(model_folder: str | os.PathLike):
    """``(Inbetweener in eval mode, Normalizer, config dict)``; :class:`CheckpointError` naming the problem."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from core.model.config import ModelConfigError
    from core.model.inbetweener import Inbetweener, InbetweenerConfig
    from core.motion_repr import Normalizer
    w, c = inbetweener_paths(model_folder)
    for f in (w, c):
        if not f.is_file():
            raise CheckpointError(f"{f} does not exist or is not a file")
    try:
        config = json.loads(c.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{c} is not valid JSON: {e}") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise CheckpointError(f"{c} is not an in-betweener config (format {FORMAT!r} expected)")
    if int(config.get("format_version", 0)) > FORMAT_VERSION:
        raise CheckpointError(f"{c} was written by a newer MoFusion (format {config['format_version']}); "
                              "upgrade MoFusion Studio to use it")
    try:
        net = Inbetweener(InbetweenerConfig.from_dict(config["model"]))
        norm = Normalizer.from_dict(config["normalization"])
    except (KeyError, TypeError, ValueError, ModelConfigError) as e:
        raise CheckpointError(f"{c} is incomplete or malformed: {e}") from None
    try:
        state = load_file(str(w))
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{w} is corrupt: {e}") from None
    result = net.load_state_dict(state, strict=False)
    if result.missing_keys or result.unexpected_keys:
        raise CheckpointError(f"{w} does not fit {c}: missing {result.missing_keys[:3]}, "
                              f"unexpected {result.unexpected_keys[:3]}")
    if norm.n_features != net.cfg.n_features:
        raise CheckpointError(f"{c}: the normaliser has {norm.n_features} features, the network {net.cfg.n_features}")
    return net.eval(), norm, config
