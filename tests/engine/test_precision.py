"""precision='bf16' is an explicit option: float32 stays the default and is untouched; bf16 runs and stays
close; an unknown precision is refused by name."""
from __future__ import annotations

import numpy as np
import pytest

from core.pipeline import Pipeline
from core.testing import make_tiny_checkpoint


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


def test_bf16_is_an_option_and_close_to_fp32(ckpt):
    fp32 = Pipeline.from_checkpoint(ckpt, device="cpu")
    assert fp32.precision == "fp32"
    bf16 = Pipeline.from_checkpoint(ckpt, device="cpu", precision="bf16")
    req = dict(n_frames=40, steps=4, seed=3)
    a = fp32.sample(fp32.request(**req)).positions
    b = bf16.sample(bf16.request(**req)).positions
    again = fp32.sample(fp32.request(**req)).positions
    np.testing.assert_array_equal(a, again)
    assert b.dtype == np.float32 and np.isfinite(b).all()
    assert not np.array_equal(a, b)                          # it did run in bf16
    assert np.abs(a - b).mean() < 0.05 * np.abs(a).mean()    # and stays close on a 4-step run
    long = bf16.sample(bf16.request(n_frames=int(bf16.window * 1.6), steps=2, seed=1)).positions
    assert np.isfinite(long).all()


def test_unknown_precision_is_refused(ckpt):
    with pytest.raises(ValueError, match="precision 'fp16'"):
        Pipeline.from_checkpoint(ckpt, device="cpu", precision="fp16")
