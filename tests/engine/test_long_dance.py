"""Long dances of the bundled model stay a person's to their end (issue: windows chained by seeds grew without
bound). A minute at the defaults on a song the model never heard, judged per 15 s block and as a whole: before the
fix the bones grew by a fifth in this minute and the pelvis rose with them (bench/reports/stability.md)."""
from __future__ import annotations

import numpy as np
import pytest

from core.plausibility import judge


@pytest.fixture(scope="module")
def pipe():
    from core.pipeline import Pipeline
    return Pipeline.from_checkpoint(device="cpu", threads=1)


def _blocks(p: np.ndarray, parents, n: int):
    par = np.array([max(v, 0) for v in parents])
    for s in range(0, p.shape[0] - n + 1, n):
        q = p[s:s + n]
        yield np.linalg.norm(q - q[:, par], axis=-1)[:, 1:].mean(), float(q[:, 0, 1].mean())


def test_a_minute_at_the_defaults_keeps_its_size_height_and_floor(pipe, shared_data):
    music = pipe.music_condition(shared_data / "music" / "sectoid" / "war_of_freedom" / "mix.ogg")
    res = pipe.sample(pipe.request(60 * 30, music=music, music_start=30.0))
    p = res.positions[0]
    j = judge(p, pipe.skeleton, pipe.fps)
    assert j.plausible, j.line()
    blocks = list(_blocks(p, pipe.skeleton.parents, 15 * 30))
    bone0, root0 = blocks[0]
    for k, (bone, root) in enumerate(blocks):
        assert abs(bone / bone0 - 1) <= 0.03, f"block {k}: mean bone {bone:.4f} m against {bone0:.4f} m"
        assert abs(root - root0) <= 0.05, f"block {k}: pelvis {root:.3f} m against {root0:.3f} m"
    assert (np.linalg.norm(p - p[:, :1], axis=-1) <= 3.0).all()


def test_a_seam_is_imposed_but_not_read_by_the_pin_channel(pipe):
    """The seam's frames reach the network's pin input as unpinned; a user's own pins are read."""
    from core.constraints import Constraint
    seen = []
    forward = pipe.model.forward

    def spy(*a, **k):
        seen.append(None if k.get("pin_mask") is None else k["pin_mask"].detach().clone())
        return forward(*a, **k)
    seed = np.repeat(pipe.sample(pipe.request(40, steps=2)).positions[0][:1], 40, axis=0)
    c = Constraint.seed_frames(seed, 20)
    try:
        pipe.model.forward = spy
        pipe.sample(pipe.request(40, steps=2, constraint=c, seam=20))
        as_seam = list(seen)
        seen.clear()
        pipe.sample(pipe.request(40, steps=2, constraint=c))
        as_pins = list(seen)
    finally:
        del pipe.model.forward
    assert as_seam and all(m is None for m in as_seam)        # nothing but the seam was pinned: no pin input
    assert as_pins and all(m is not None and bool(m[..., :20].all()) for m in as_pins)
