"""Values as plain JSON types, for everything the project writes as JSON (clip metadata, checkpoint configs,
project files, evaluation results): numpy arrays and scalars become lists and Python numbers, paths become
strings, and anything JSON cannot hold is refused with its type named, before a file is touched."""
from __future__ import annotations

import math
import os

import numpy as np


def json_safe(obj, *, finite: bool = False, digits: int | None = None, what: str = "the value"):
    """A copy of ``obj`` made of dicts (keys as strings), lists, strings, numbers, booleans and None.

    ``finite``: NaN and infinities become None (for JSON written with ``allow_nan=False`` where a missing
    number is expected); otherwise they stay, and ``json.dumps(..., allow_nan=False)`` refuses them.
    ``digits``: floats rounded to that many decimals. Raises ``TypeError`` naming ``what`` and the type of a
    value JSON cannot store.
    """
    def clean(x):
        if isinstance(x, dict):
            return {str(k): clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, np.ndarray):
            return clean(x.tolist())
        if isinstance(x, np.generic):
            x = x.item()
        if x is None or isinstance(x, (str, bool)):
            return x
        if isinstance(x, int):
            return int(x)
        if isinstance(x, float):
            if finite and not math.isfinite(x):
                return None
            return float(x) if digits is None else round(float(x), digits)
        if isinstance(x, os.PathLike):
            return os.fspath(x)
        raise TypeError(f"{what} holds a {type(x).__name__}, which JSON cannot store")

    return clean(obj)
