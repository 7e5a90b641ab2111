"""Regenerating only the windows a pin edit touches: the plan, exact pins, frames outside bit for bit."""
from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from core.constraints import Constraint
from core.diffusion.local_edit import EditResult, edit_stream, plan_windows
from core.diffusion.long import LongProgress


def test_plan_grows_changes_by_the_context_and_merges_close_ones():
    changed = np.zeros(1000, bool)
    changed[[100, 130, 700]] = True
    windows = plan_windows(changed, context=20, seam=5, max_frames=400)
    assert windows == [(75, 156), (675, 726)]
    for s, e in windows:
        assert e - s <= 400
    assert plan_windows(np.zeros(10, bool), 3) == []
    edge = np.zeros(50, bool)
    edge[0] = True
    assert plan_windows(edge, context=10, seam=4) == [(0, 15)]


def test_a_long_run_of_changes_is_cut_into_overlapping_windows():
    changed = np.zeros(2000, bool)
    changed[100:1500] = True
    windows = plan_windows(changed, context=30, seam=8, max_frames=300)
    assert windows[0][0] == 62 and windows[-1][1] == 1538
    assert all(e - s <= 300 for s, e in windows)
    for (_, e0), (s1, _) in pairwise(windows):
        assert s1 == e0 - 16          # the next window's seam rests on frames the previous one redrew
    with pytest.raises(ValueError, match="too short"):
        plan_windows(changed, context=1, seam=8, max_frames=20)


@pytest.fixture(scope="module")
def pipe(tmp_path_factory):
    from core.pipeline import Pipeline
    from core.testing import make_tiny_checkpoint
    return Pipeline.from_checkpoint(make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"), window=64), threads=1)


def test_only_the_windows_change_and_pins_and_seams_hold(pipe):
    n = 400
    base = pipe.sample(pipe.request(n, steps=3, seed=1)).positions[0]
    pins = Constraint.keyframes(base + np.float32(0.05), [150])
    changed = np.zeros(n, bool)
    changed[150] = True
    windows = plan_windows(changed, context=20, seam=6, max_frames=96)
    reports = []
    gen = edit_stream(pipe.stream, lambda k, t0, c, w: pipe.request(k, steps=3, seed=2, constraint=c),
                      base, windows, pins, seam=6)
    while True:
        try:
            reports.append(next(gen))
        except StopIteration as stop:
            result = stop.value
            break
    assert isinstance(result, EditResult) and all(isinstance(r, LongProgress) for r in reports)
    (s, e), = windows
    out = result.positions[0]
    a, b = result.regions[0]
    assert (a, b) == (s + 6, e - 6)
    np.testing.assert_array_equal(out[:a], base[:a])         # bit for bit outside, seams included
    np.testing.assert_array_equal(out[b:], base[b:])
    assert np.abs(out[150] - (base[150] + 0.05)).max() < 1e-5
    assert np.abs(out[a:b] - base[a:b]).max() > 1e-3
    assert reports[0].start_frame == s and reports[0].step.preview.shape[1] == e - s


def test_bad_windows_are_refused(pipe):
    base = np.zeros((50, 22, 3), np.float32)
    with pytest.raises(ValueError, match="outside the motion"):
        edit_stream(pipe.stream, None, base, [(40, 60)])
    with pytest.raises(ValueError, match="no window"):
        edit_stream(pipe.stream, None, base, [])
