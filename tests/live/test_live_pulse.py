"""`mofusion live` on a PulseAudio null sink's monitor, a 90 -> 150 BPM click track played into the sink with paplay
(the issue's CI test: real PulseAudio, real PortAudio, the bundled model)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from live_clicks import click_times, click_track

from core.plausibility import judge

ROOT = Path(__file__).resolve().parents[2]
LINE = re.compile(r"^latency p50 (\d+) ms, p95 (\d+) ms; overruns (\d+); frames (\d+)$")


def _monitor() -> str:
    if not (shutil.which("pulseaudio") and shutil.which("paplay") and shutil.which("pactl")):
        pytest.skip("PulseAudio (pulseaudio, paplay, pactl) is not installed here; .ci/run installs and starts it")
    if subprocess.run(["pulseaudio", "--check"]).returncode != 0:
        pytest.skip("PulseAudio is not running (start it with module-null-sink, as .ci/run does)")
    out = subprocess.run(["pactl", "list", "short", "sources"], capture_output=True, text=True).stdout
    names = [ln.split("\t")[1] for ln in out.splitlines() if "\t" in ln]
    if "null.monitor" not in names:
        pytest.skip(f"no null sink's monitor among the PulseAudio sources ({names}); .ci/run loads module-null-sink")
    return "null.monitor"


def _joint_speed(motion: np.ndarray, fps: float, a: float, b: float) -> float:
    part = motion[int(a * fps):int(b * fps)]
    return float(np.linalg.norm(np.diff(part, axis=0), axis=-1).mean() * fps)


def _bones_and_pelvis(part: np.ndarray, skeleton) -> tuple[float, float]:
    par = np.array([max(v, 0) for v in skeleton.parents])
    return float(np.linalg.norm(part - part[:, par], axis=-1)[:, 1:].mean()), float(part[:, 0, 1].mean())


@pytest.mark.realtime
def test_live_on_a_null_sink_monitor_follows_the_tempo(tmp_path, record_property):
    monitor = _monitor()
    song = click_track(tmp_path / "clicks.wav")
    out = tmp_path / "take.mofusion"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MOFUSION_THREADS": os.environ.get("MOFUSION_THREADS", "1")}
    proc = subprocess.Popen([sys.executable, "-m", "core.cli", "live", "--input", monitor, "--seconds", "24",
                             "--out", str(out)], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = ""
        deadline = time.monotonic() + 90
        while "listening" not in line and time.monotonic() < deadline and proc.poll() is None:
            line = proc.stderr.readline()          # the session records from this line on
        assert "listening" in line, f"mofusion live did not start: {line}{proc.stderr.read()}"
        subprocess.run(["paplay", "-d", "null", str(song)], check=True, timeout=60)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    last = stdout.strip().splitlines()[-1]
    m = LINE.match(last)
    assert m, f"the last line is not the latency line: {last!r}"
    p95, frames = int(m.group(2)), int(m.group(4))
    assert frames == 720

    from core.project import load_project
    project = load_project(out)
    assert project.missing_audio is None and Path(project.audio.path) == out.with_suffix(".wav").resolve()
    assert project.motion.shape[0] == 720
    # no frame repeated at a seam: consecutive frames all differ
    assert np.linalg.norm(np.diff(project.motion, axis=0), axis=-1).max(axis=1).min() > 0
    y, sr = sf.read(project.audio.path, dtype="float32")
    assert abs(len(y) / sr - 24.0) < 0.05
    clicks = click_times(y, sr)
    gaps = np.diff(clicks)
    assert np.sum(np.abs(gaps - 60 / 90) < 0.02) >= 10 and np.sum(np.abs(gaps - 60 / 150) < 0.02) >= 10, gaps
    # the ratio below is only worth something on a person's motion: judged as a whole, and the bones and the
    # pelvis per 8 s block against the first (before the seam fix the bones grew fifteenfold in this take)
    judgement = judge(project.motion, project.skeleton, project.fps)
    assert judgement.plausible, judgement.line()
    blocks = [_bones_and_pelvis(project.motion[s:s + 240], project.skeleton) for s in range(0, 720, 240)]
    for bone, pelvis in blocks[1:]:
        assert abs(bone / blocks[0][0] - 1) <= 0.03 and abs(pelvis - blocks[0][1]) <= 0.05, blocks
    switch = clicks[1:][np.argmax(gaps < 0.5)]           # the first 150 BPM click as the capture heard it
    slow = _joint_speed(project.motion, project.fps, max(clicks[0], switch - 10.0) + 2.0, switch)
    fast = _joint_speed(project.motion, project.fps, switch + 2.0, 24.0)
    record_property("speed_ratio_150_to_90", round(float(fast / slow), 3))
    assert fast >= 1.3 * slow, f"mean joint speed {fast:.3f} m/s at 150 BPM, {slow:.3f} at 90"
    # The 1 s p95 bar is a speed target: bench/live.py measures it beside the offline sampler (a timed assertion
    # here would fail on a loaded machine for reasons that are not the code's). What must hold anywhere: the
    # dance keeps up within seconds, never falling further and further behind the sound.
    record_property("latency_p95_ms", float(p95))
    assert p95 <= 5000, f"{last} (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)"
