"""Seeded full sampling loops against stored numbers (the diffusers habit): a change to the sampler, the
schedulers, the model or the seeding that alters results shows up here. Numbers from torch 2.13 on the CPU. The
loop runs without the character (core.character, tested on its own), so that these numbers stay the sampler's."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core.pipeline import Pipeline
from core.testing import make_tiny_checkpoint

STORED = {  # sampler: (steps, mean, sum of |x|, x[0, 5, 3, 1])
    "ddpm": (50, -12.512715339660645, 83131.90625, 56.74179458618164),
    "ddim": (8, -8.838591575622559, 64737.60546875, 41.35105514526367),
    "dpmpp": (8, -8.852462768554688, 64608.26171875, 41.35074996948242),       # log-SNR spacing
    "unipc": (8, -8.856773376464844, 64613.4765625, 41.29008102416992),
}


@pytest.fixture(scope="module")
def pipe(tmp_path_factory):
    return Pipeline.from_checkpoint(make_tiny_checkpoint(tmp_path_factory.mktemp("c") / "t", seed=0), device="cpu")


@pytest.mark.parametrize("sampler", sorted(STORED))
def test_seeded_loop_reproduces_stored_numbers(pipe, sampler):
    steps, mean, abs_sum, value = STORED[sampler]
    req = pipe.request(24, sampler=sampler, steps=steps, seed=7, guidance_music=1.0, guidance_text=1.0)
    r = pipe.sample(dataclasses.replace(req, character=None)).positions
    np.testing.assert_allclose([r.mean(), np.abs(r).sum(), r[0, 5, 3, 1]], [mean, abs_sum, value], rtol=2e-4)
