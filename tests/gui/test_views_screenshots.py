"""All four views with realistic data in one window, grabbed to PNGs (and checked not to be blank).

Set ``MOFUSION_SCREENSHOTS=<folder>`` to keep the images (``views.png`` is the composite used in
``docs/screenshots``); otherwise they go to pytest's temporary folder.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtWidgets import QGridLayout, QWidget
from scipy.spatial.transform import Rotation

from core.skeleton import SMPL22
from mofusion_gui.views import AttentionPanel, MetricsPanel, SkeletonViewport, TimelineView, colors, opengl_available

pytestmark = pytest.mark.gui

MOTION_FPS, AUDIO_FPS = 30.0, 31.25
STRIDES = {"down0": 1, "down1": 2, "down2": 4, "mid": 8, "up2": 4, "up1": 2, "up0": 1}
# Local joint rotations of a dance pose (rotation vectors in degrees), SMPL joint names.
DANCE_POSE = {
    "pelvis": (0, 25, 0), "spine1": (8, 0, 4), "spine3": (0, -10, 0), "neck": (-8, 10, 0),
    "left_hip": (-65, 0, -8), "left_knee": (85, 0, 0), "right_hip": (8, 0, 6), "right_knee": (12, 0, 0),
    "left_shoulder": (0, -20, 60), "left_elbow": (0, -55, 25),
    "right_shoulder": (0, 25, 70), "right_elbow": (0, 80, 0),
}


def forward_kinematics(skeleton, local_rotvecs_deg: dict, root=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World joint positions from the rest offsets and per-joint local rotations (degrees)."""
    offsets = np.asarray(skeleton.rest_offsets)
    n = skeleton.n_joints
    glob = [None] * n
    pos = np.zeros((n, 3))
    for j, p in enumerate(skeleton.parents):
        local = Rotation.from_rotvec(np.radians(local_rotvecs_deg.get(skeleton.joint_names[j], (0, 0, 0))))
        if p < 0:
            glob[j], pos[j] = local, np.asarray(root, dtype=float)
        else:
            glob[j] = glob[p] * local
            pos[j] = pos[p] + glob[p].apply(offsets[j])
    pos[:, 1] -= pos[:, 1].min()  # the lowest foot on the floor
    return pos


def synthetic_attention(n_frames: int, n_audio: int, beats: np.ndarray, n_steps: int = 5, heads: int = 4):
    """Attention that peaks on beats near the diagonal, sharpest at the bottleneck and late steps."""
    t_q = np.arange(n_frames) / MOTION_FPS
    t_a = np.arange(n_audio) / AUDIO_FPS
    bump = np.exp(-0.5 * ((t_a[:, None] - beats[None, :]) / 0.035) ** 2).sum(1)
    sharp = {"down0": 0.6, "down1": 1.2, "down2": 2.2, "mid": 3.5, "up2": 2.5, "up1": 1.4, "up0": 0.7}
    rng = np.random.default_rng(0)
    steps = []
    for s in range(n_steps):
        progress = (s + 1) / n_steps
        d = {}
        for name, stride in STRIDES.items():
            tq = t_q[::stride][: n_frames // stride]
            local = -0.5 * ((t_a[None, :] - tq[:, None]) / 0.45) ** 2
            maps = []
            for h in range(heads):
                logits = (local + sharp[name] * progress * (0.6 + 0.2 * h) * bump[None, :]
                          + 0.4 * (1.2 - progress) * rng.standard_normal((len(tq), n_audio)))
                e = np.exp(logits - logits.max(1, keepdims=True))
                maps.append(e / e.sum(1, keepdims=True))
            d[name] = np.stack(maps).astype(np.float32)
        steps.append(d)
    return steps


def beat_mass_score(beats: np.ndarray):
    def score(attn: np.ndarray) -> str:
        t_a = np.arange(attn.shape[1]) / AUDIO_FPS
        near = np.abs(t_a[:, None] - beats[None, :]).min(1) <= 2 / AUDIO_FPS
        mass = float(attn[:, near].sum() / attn.sum())
        return f"attention within ±64 ms of a beat: {mass:.2f} (uniform: {near.mean():.2f})"
    return score


def _count_near(img, rgb, tol=40) -> int:
    a = np.asarray(img, dtype=int)[..., :3]
    return int((np.abs(a - np.array(rgb)).max(-1) < tol).sum())


def _count_blue(img) -> int:
    """Pixels of the shaded left-side bone colour (blue well above red), whatever the lighting."""
    a = np.asarray(img, dtype=int)
    return int(((a[..., 2] - a[..., 0] > 80) & (a[..., 2] > 140)).sum())


def _qimage_array(qimg) -> np.ndarray:
    from PySide6.QtGui import QImage
    q = qimg.convertToFormat(QImage.Format.Format_RGB888)
    w, h, bpl = q.width(), q.height(), q.bytesPerLine()
    return np.frombuffer(q.constBits(), np.uint8).reshape(h, bpl)[:, : 3 * w].reshape(h, w, 3).copy()


def test_views_screenshots(qtbot, shared_data, tmp_path):
    import soundfile as sf

    ok, reason = opengl_available()
    if not ok:
        pytest.skip(reason)
    out = Path(os.environ.get("MOFUSION_SCREENSHOTS", tmp_path))
    out.mkdir(parents=True, exist_ok=True)

    audio, sr = sf.read(shared_data / "music" / "loops_cc0" / "loop_amen.flac", dtype="float32")
    song = np.concatenate([audio] * 4)  # the loop, four times: about 7 s
    duration = len(song) / sr
    beats = np.arange(0.0, duration, 0.5)
    rng = np.random.default_rng(1)
    kept = rng.random(len(beats)) > 0.25  # the dancer hits most beats, a little early or late
    kin_beats = np.clip(beats[kept] + rng.normal(0, 0.04, kept.sum()), 0.0, duration)

    window = QWidget()
    window.setStyleSheet(f"background: {colors.PLOT_BACKGROUND}; color: #dddddd;")
    grid = QGridLayout(window)
    viewport = SkeletonViewport()
    attention = AttentionPanel()
    metrics = MetricsPanel()
    timeline = TimelineView()
    grid.addWidget(viewport, 0, 0)
    grid.addWidget(attention, 0, 1)
    grid.addWidget(metrics, 0, 2)
    grid.addWidget(timeline, 1, 0, 1, 3)
    grid.setColumnStretch(0, 5)
    grid.setColumnStretch(1, 5)
    grid.setColumnStretch(2, 2)
    grid.setRowStretch(0, 4)
    grid.setRowStretch(1, 1)
    qtbot.addWidget(window)
    window.resize(1500, 720)
    window.show()
    qtbot.waitExposed(window)

    # 3D view: a dance pose, two pinned keyframes as ghosts, the root's circling path
    theta = np.linspace(0, 1.6 * np.pi, 120)
    trail = np.column_stack([0.8 * np.sin(theta), np.full_like(theta, 0.92), 0.8 * (1 - np.cos(theta)) - 0.4])
    viewport.set_skeleton(SMPL22)
    pose = forward_kinematics(SMPL22, DANCE_POSE, root=(0.0, 0.0, 0.0))
    pose[:, [0, 2]] += trail[-1, [0, 2]] - pose[0, [0, 2]]
    ghost_a = forward_kinematics(SMPL22, {"pelvis": (0, -40, 0), "left_shoulder": (0, 0, -70),
                                          "right_shoulder": (0, 0, 70)})
    ghost_a[:, [0, 2]] += trail[30, [0, 2]] - ghost_a[0, [0, 2]]
    ghost_b = forward_kinematics(SMPL22, {"pelvis": (0, 80, 0), "right_hip": (-50, 0, 0), "right_knee": (70, 0, 0),
                                          "left_shoulder": (0, 0, 80), "right_shoulder": (0, 0, -80)})
    ghost_b[:, [0, 2]] += trail[75, [0, 2]] - ghost_b[0, [0, 2]]
    viewport.set_pose(pose)
    viewport.set_ghosts([ghost_a, ghost_b])
    viewport.set_trail(trail)
    viewport.plotter.camera.focal_point = (0.0, 0.8, 0.3)
    viewport.plotter.camera.position = (3.2, 2.1, 4.6)
    viewport.plotter.renderer.ResetCameraClippingRange()

    # timeline
    timeline.set_audio(song, sr)
    timeline.set_music_beats(beats)
    timeline.set_kinematic_beats(kin_beats)
    timeline.set_keyframes([1.0, 3.5, 5.5])
    timeline.set_seed_range(0.0, 1.33)
    timeline.set_loop(2.0, 4.0)
    timeline.set_window(4.5, 5.5)
    timeline.set_playhead(2.6)

    # attention over the first 4 s of the song
    n_frames, n_audio = int(4 * MOTION_FPS), int(round(4 * AUDIO_FPS))
    win_beats = beats[beats < 4.0]
    maps = synthetic_attention(n_frames, n_audio, win_beats)
    attention.set_attention(maps, STRIDES, MOTION_FPS, AUDIO_FPS, win_beats,
                            step_labels=[999, 750, 500, 250, 0])
    attention.set_score_function(beat_mass_score(win_beats))
    attention.set_selection(level="mid", head="mean", step="last")
    attention.set_playhead(2.6)

    metrics.set_metrics({
        "BAS (FACT)": (0.2531, "", "Beat Alignment Score as in FACT: mean over motion beats of the Gaussian "
                                   "(sigma = 3 frames) of the distance to the nearest music beat"),
        "BAS (Bailando)": (0.2412, "", "Bailando's definition: smoothed joint speed, mean over music beats"),
        "foot skating": (0.021, "m/s", "mean horizontal foot speed while the foot touches the floor"),
        "PFC": (0.94, "", "physical foot contact score (EDGE): lower is more plausible"),
        "bone-length std": (0.0031, "m", "temporal std of each bone length, averaged (the L_s loss)"),
        "L/R symmetry": (0.0047, "m", "mean |BL(left) - BL(right)| over mirrored bone pairs (the L_a loss)"),
    })
    qtbot.wait(100)
    viewport.render_now()
    qtbot.wait(50)

    composite = window.grab()
    composite.save(str(out / "views.png"))
    for name, w in (("viewport", viewport), ("timeline", timeline), ("attention", attention), ("metrics", metrics)):
        w.grab().save(str(out / f"{name}.png"))
    attention.export_png(out / "attention_export.png")
    img = _qimage_array(viewport.grab().toImage())
    assert _count_blue(img) > 200   # the left-side bones were drawn
    tl = _qimage_array(timeline.grab().toImage())
    assert _count_near(tl, colors.rgb255(colors.PLAYHEAD), tol=30) > 50
    # the diagnostics variant of the 3D view
    lengths = SMPL22.bone_lengths(pose)
    rest = SMPL22.bone_lengths(forward_kinematics(SMPL22, {}))
    err = np.abs(lengths - rest) + np.linspace(0, 0.02, len(lengths))
    viewport.set_bone_scalars(err, "bone-length error (m)", clim=(0.0, 0.02))
    viewport.render_now()
    qtbot.wait(50)
    viewport.grab().save(str(out / "viewport_diagnostics.png"))

    diag = _qimage_array(viewport.grab().toImage())
    changed = (np.abs(diag.astype(int) - img.astype(int)).max(-1) > 40).sum()
    assert changed > 500  # bones recoloured and a colour bar drawn
    assert (out / "views.png").stat().st_size > 50_000
