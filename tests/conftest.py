"""Shared test setup: warnings are errors (pyproject), torch kept to one thread so the suite shares 2 cores, and
the long runs kept for CI's second pass (``--long``)."""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MOFUSION_BEATS_IDLE_S", "3600")   # one beat-tracking helper serves the whole run
# Each test process (the suite runs on pytest-xdist's workers) keeps the app's autosave and settings in a folder of
# its own: a window in one worker never finds another's autosave as a crash to recover, nor the user's real one.
# (XDG_CONFIG_HOME stays: PulseAudio's clients find their cookie there; tests/gui/conftest.py moves QSettings.)
TEST_HOME = tempfile.mkdtemp(prefix="mofusion-tests-")
atexit.register(shutil.rmtree, TEST_HOME, True)
os.environ["XDG_STATE_HOME"] = os.path.join(TEST_HOME, "state")
# ... and compiles librosa's numba functions into a cache of its own (its beat-tracking helper shares it), kept
# between runs: two workers compiling one cached gufunc into one folder can leave its halves from different
# compilations, and the next call segfaults (numba issue #10128; a fresh clone's first run crashed 9 workers)
os.environ["NUMBA_CACHE_DIR"] = str(Path(__file__).resolve().parent.parent / ".cache" / "numba"
                                    / os.environ.get("PYTEST_XDIST_WORKER", "main"))

from core.paths import data_root  # noqa: E402

# The long runs (a soak of hundreds of edit cycles, the memory peaks of large refusals) and the full fuzz budget
# run where --long or MOFUSION_LONG_TESTS=1 asks: CI's second pass (.ci/run). The README's command runs the rest,
# the fuzz tests on a smaller derandomised budget (tests/robustness/fuzzing.py).
LONG_ENV = "MOFUSION_LONG_TESTS"


def long_runs_enabled(config=None) -> bool:
    return os.environ.get(LONG_ENV) == "1" or bool(config is not None and config.getoption("--long"))


def pytest_addoption(parser):
    parser.addoption("--long", action="store_true", default=False,
                     help=f"also run the tests marked long and the full fuzz budget (or set {LONG_ENV}=1)")


def pytest_configure(config):
    if config.getoption("--long"):
        os.environ[LONG_ENV] = "1"          # read by the fuzz budget when its module loads
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass


def pytest_collection_modifyitems(config, items):
    if long_runs_enabled(config):
        return
    skip = pytest.mark.skip(reason=f"a long run: CI's second pass runs it (pytest --long, or {LONG_ENV}=1)")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def shared_data():
    """The real data folder (../shared/data or $MOFUSION_DATA); tests needing it skip with the reason."""
    root = data_root()
    if not (root / "motion").is_dir():
        pytest.skip(f"real data not found at {root} (set MOFUSION_DATA)")
    return root
