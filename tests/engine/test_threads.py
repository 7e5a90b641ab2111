"""torch's threads default to the cores other processes leave free (spinning OpenMP threads on busy cores
stall every operation)."""
from __future__ import annotations

import os

import pytest

import core.device as device


@pytest.mark.parametrize("cores,load,expected", [(2, 0.1, 2), (2, 0.6, 1), (2, 1.2, 1), (2, 7.5, 1),
                                                 (16, 0.0, 16), (16, 3.4, 13), (16, 40.0, 1), (1, 0.0, 1)])
def test_default_threads_leave_busy_cores_alone(monkeypatch, cores, load, expected):
    monkeypatch.setattr(os, "cpu_count", lambda: cores)
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    assert device.default_threads() == expected


def test_without_a_load_average_every_core_is_used(monkeypatch):
    def missing():
        raise OSError("no load average here")
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    monkeypatch.setattr(os, "getloadavg", missing)
    assert device.default_threads() == 8


def test_the_environment_and_the_first_setting_win(monkeypatch):
    calls = []
    monkeypatch.setattr(device, "_threads_configured", None)
    monkeypatch.setattr(device.torch, "set_num_threads", calls.append)
    monkeypatch.setattr(device.torch, "set_num_interop_threads", lambda n: None)
    monkeypatch.setattr(device.torch, "get_num_threads", lambda: calls[-1])
    monkeypatch.setenv("MOFUSION_THREADS", "3")
    assert device.configure_threads(1) == 3
    assert device.configure_threads(2) == 3 and calls == [3]      # set once
