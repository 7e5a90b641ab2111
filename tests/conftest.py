"""Shared test setup: warnings are errors (pyproject), torch kept to one thread so the suite shares 2 cores."""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MOFUSION_BEATS_IDLE_S", "3600")   # one beat-tracking helper serves the whole run

from core.paths import data_root  # noqa: E402


def pytest_configure(config):
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass


@pytest.fixture(scope="session")
def shared_data():
    """The real data folder (../shared/data or $MOFUSION_DATA); tests needing it skip with the reason."""
    root = data_root()
    if not (root / "motion").is_dir():
        pytest.skip(f"real data not found at {root} (set MOFUSION_DATA)")
    return root
