"""In-betweening in the real window (Xvfb): keys pinned from the first frame to the last and resampled with two
candidates give the most likely in-between as the first candidate, keys exact, and the status line says how the
keys were joined; the "Keys' texture" control is the request's inbetween_strength."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from gui_helpers import open_editor

pytest.importorskip("pytestqt")
from test_app import WAIT_MS, generate  # noqa: E402

from core.io.inbetweener_file import save_inbetweener  # noqa: E402
from core.model.inbetweener import Inbetweener, InbetweenerConfig  # noqa: E402
from core.testing import make_tiny_checkpoint  # noqa: E402

pytestmark = pytest.mark.gui


@pytest.fixture
def window(qtbot, tmp_path, monkeypatch):
    ckpt = tmp_path / "ckpt"
    make_tiny_checkpoint(ckpt, music=False, text=False)
    cfg = InbetweenerConfig(n_features=66, width=8, dilations=(1, 2))
    norm = json.loads((ckpt / "config.json").read_text())["normalization"]
    torch.manual_seed(0)
    save_inbetweener(ckpt, Inbetweener(cfg).state_dict(), {"model": cfg.to_dict(), "normalization": norm, "fps": 30.0})
    w = open_editor(qtbot, ckpt, tmp_path, monkeypatch)
    yield w
    w.close()


def test_resampling_keys_gives_the_most_likely_inbetween_first(qtbot, window):
    w, md = window, window.model
    generate(qtbot, w, length_s=2.0, steps=4)
    first = np.array(md.motion, copy=True)
    keys = [0, 20, 40, md.n_frames - 1]
    for f in keys:
        w.editing.pin_keyframe(f)
    w.controls.inbetween_strength.setValue(0.5)
    assert w.controls.settings().sampling.inbetween_strength == 0.5
    md.update_settings(candidates=2, live_resample=False)
    messages = []
    md.status.connect(lambda text, ms: messages.append(text))
    with qtbot.waitSignal(w.generation_applied, timeout=WAIT_MS) as blocker:
        w.generation.resample()
    result = blocker.args[0]
    assert result.positions.shape[0] == 2 and result.inbetween_by
    np.testing.assert_allclose(result.positions[:, keys], np.broadcast_to(first[keys], (2, 4, 22, 3)), atol=2e-3)
    assert any("keys joined by" in m and "1 more with the dance's texture" in m for m in messages), messages
    assert not np.allclose(result.positions[0], result.positions[1], atol=1e-3)     # the texture differs
