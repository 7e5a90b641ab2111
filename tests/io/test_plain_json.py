"""json_safe: the one converter of numpy values (and paths) to plain JSON, for every JSON file the project writes."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from core.io.plain_json import json_safe


def test_numpy_values_paths_and_keys_become_plain_json():
    value = {"a": np.arange(3, dtype=np.int64), 2: (np.float32(0.5), np.bool_(True)), "p": Path("x/y.wav"),
             "nested": [{"m": np.ones((2, 2), np.float32)}], "s": np.str_("waltz"), "none": None}
    out = json_safe(value)
    assert out == {"a": [0, 1, 2], "2": [0.5, True], "p": "x/y.wav", "nested": [{"m": [[1.0, 1.0], [1.0, 1.0]]}],
                   "s": "waltz", "none": None}
    assert type(out["a"][0]) is int and type(out["2"][0]) is float and type(out["2"][1]) is bool
    assert json.loads(json.dumps(out)) == out


def test_non_finite_numbers_stay_or_become_none_and_floats_round():
    kept = json_safe([np.nan, np.float64(np.inf), 1.0])
    assert math.isnan(kept[0]) and kept[1] == math.inf
    with pytest.raises(ValueError):
        json.dumps(kept, allow_nan=False)
    assert json_safe({"x": np.array([np.nan, -np.inf, 2.0])}, finite=True) == {"x": [None, None, 2.0]}
    assert json_safe([1.23456789, np.float32(2.5), 3], digits=3) == [1.235, 2.5, 3]


def test_what_json_cannot_hold_is_refused_with_its_type():
    with pytest.raises(TypeError, match="the project holds a set, which JSON cannot store"):
        json_safe({"pins": {1, 2}}, what="the project")
    with pytest.raises(TypeError, match="holds a complex"):
        json_safe(np.complex64(1j))
