"""Fixtures of the robustness tests: one valid seed file of every format, built once per session."""
from __future__ import annotations

from types import SimpleNamespace

import fuzzing as F
import pytest


@pytest.fixture(scope="session")
def seeds(tmp_path_factory):
    d = tmp_path_factory.mktemp("seeds")
    asf, amc = F.seed_asf_amc(d)
    return SimpleNamespace(
        folder=d, bvh=F.seed_bvh(d), asf=asf, amc=amc, deepmimic=F.seed_deepmimic(d),
        positions_npy=F.seed_positions_npy(d), aistpp=F.seed_aistpp(d), humanml3d=F.seed_humanml3d(d),
        project=F.seed_project(d), npz=F.seed_npz(d), checkpoint=F.seed_checkpoint(d), audio=F.seed_audio(d),
        beats_json=F.seed_beats_json(d), midi=F.seed_midi(d), dance_melody=F.seed_dance_melody(d))
