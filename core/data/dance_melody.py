"""The "Dance with Melody" format (Tang, Jia and Mao, ACM MM 2018): ballroom dances captured to their music.

One folder per dance, e.g. ``DANCE_W_1/`` (``C`` cha-cha, ``R`` rumba, ``T`` tango, ``W`` waltz), holding
``skeletons.json`` (``{"length": T, "center": [[x, y, z]] * T, "skeletons": [[[x, y, z]] * 23] * T}``: the body
centre in the room and 23 points relative to it, centimetres, Y up, 25 fps), ``config.json``
(``{"start_position": s, "end_position": e}``: the dance covers the song from ``s / 25`` seconds on) and
``audio.mp3`` (the song; missing for a few dances).

Which point is which, worked out from the data (``tests/data/test_loader_dance_melody.py`` checks each fact on
the real files): the centre sits at hip height and is the pelvis; point 2, 12-13 cm above it, is the lower
spine (SMPL's spine1, 12.4 cm above the pelvis); 0 and 1 are the two sides of the head (11 cm apart, 0 nearer
shoulder 3, 1 nearer shoulder 12); 3-4-5-6 and 12-13-14-15 are the arms: shoulder, elbow (28-33 cm below the
shoulder: the upper arm), a forearm marker, and the wrist (23-25 cm from the elbow: the forearm); 21 and 22 are
extra hand markers 4-7 cm from 14 and 6, not used. 7-8-9 and 16-17-18 are hip, knee (45-47 cm: the thigh) and
ankle (31 cm: the shin); 10/19 are the heels and 11/20 the toes (farther from the ankle, lower, and where the
knees point). Sides: with Y up and the body facing its toes, in a right-handed frame the 16-20 leg and the 12-15
arm lie on +X, which SMPL calls left; the 12-15 hand is also the one held high most of the time, as the leader's
left hand is in a closed ballroom hold. Both facts agree only if the capture frame is right-handed, which is
what this loader assumes (the authors do not say). Derived joints: the head is the midpoint of 0 and 1; the neck
lies between the shoulders' midpoint and the head where SMPL's rest pose puts it; spine2/3 and the collars are
filled along their chains by :mod:`core.data.retarget`; SMPL's feet are the toes.

The markers are noisy (bone lengths vary by 1.5-5 cm from frame to frame): with ``rigid=True`` (the default)
the clip is refitted onto one fixed length per bone with :func:`core.rig.fit_rig`, so that a model learns
rigid bones and a BVH of the clip is exact. Each folder is one dancer; the offsets are fitted per folder. The
capture's height drifts by up to 30 cm over a dance; :func:`remove_height_drift` puts the feet back on the floor.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from core.character import FLOOR_SMOOTH_S, FLOOR_WINDOW_S, floor_curve
from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.retarget import IDX, REST, RetargetError, output_times, retarget_positions
from core.data.rotations import resample_linear
from core.io.plain_json import json_safe
from core.limits import (
    AUDIO_SECONDS,
    MOTION_FRAMES,
    MOTION_JSON_BYTES,
    MOTION_SECONDS,
    SMALL_FILE_BYTES,
    check_declared,
    check_file_size,
    check_resampled,
    check_values,
)

SOURCE_FPS = 25.0
N_POINTS = 23
STYLES = {"C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz"}
FOLDER_RE = re.compile(r"^DANCE_([CRTW])_(\d+)$")
MIN_FRAMES = 2

# Source point (or derived point) for each SMPL22 joint; the fillable joints (spine2/3, collars) are derived.
POINT_NAMES = [f"p{i}" for i in range(N_POINTS)] + ["pelvis_est", "head_mid", "neck_est"]
JOINT_MAP = {
    "pelvis": "pelvis_est", "spine1": "p2", "neck": "neck_est", "head": "head_mid",
    "left_hip": "p16", "left_knee": "p17", "left_ankle": "p18", "left_foot": "p20",
    "right_hip": "p7", "right_knee": "p8", "right_ankle": "p9", "right_foot": "p11",
    "left_shoulder": "p12", "left_elbow": "p13", "left_wrist": "p15",
    "right_shoulder": "p3", "right_elbow": "p4", "right_wrist": "p6",
}
# Where SMPL's rest pose puts the neck between the shoulders' midpoint (0) and the head (1), in height.
_MID_SHOULDER_Y = 0.5 * (REST[IDX["left_shoulder"], 1] + REST[IDX["right_shoulder"], 1])
# The pelvis between the hips' midpoint (0) and spine1 (1), in height: inside the hips-spine triangle, so that
# it moves with it (the file's "center" wanders by centimetres against the hips, which no rig can follow).
_MID_HIP_Y = 0.5 * (REST[IDX["left_hip"], 1] + REST[IDX["right_hip"], 1])
PELVIS_FRACTION = float((REST[IDX["pelvis"], 1] - _MID_HIP_Y) / (REST[IDX["spine1"], 1] - _MID_HIP_Y))
NECK_FRACTION = float((REST[IDX["neck"], 1] - _MID_SHOULDER_Y) / (REST[IDX["head"], 1] - _MID_SHOULDER_Y))


def style_of(name: str) -> str | None:
    """``"DANCE_W_12"`` -> ``"waltz"``; ``None`` for a name outside the dataset's scheme."""
    m = FOLDER_RE.match(name)
    return STYLES[m.group(1)] if m else None


def style_texts(style: str | None) -> list[str]:
    """The captions of a dance of ``style``: the prompt the app offers first, then two paraphrases."""
    if not style:
        return ["a person dances"]
    article = "an" if style[0] in "aeiou" else "a"
    return [f"{article} {style}", f"a person dances {article} {style}", f"{style}"]


def _folder_and_file(path: Path) -> tuple[Path, Path]:
    if path.is_dir():
        return path, path / "skeletons.json"
    return path.parent, path


def _read_json(path: Path, what: str, limit: int = MOTION_JSON_BYTES):
    if not path.is_file():
        raise MotionFormatError(f"the dance has no {what} ({path.name} is missing)", path)
    check_file_size(path, limit, what, lambda m: MotionFormatError(m, path))
    try:
        with open(path, "rb") as f:
            return json.loads(f.read().decode("utf-8"))
    except UnicodeDecodeError:
        raise MotionFormatError(f"{what} is not UTF-8 text", path) from None
    except json.JSONDecodeError as e:
        end = " (the file ends early: truncated?)" if e.pos >= len(e.doc.rstrip()) else ""
        raise MotionFormatError(f"{what} is not valid JSON: {e.msg}{end}", path, e.lineno) from None
    except RecursionError:
        raise MotionFormatError(f"{what} is nested too deeply to be read", path) from None
    except ValueError as e:     # e.g. an integer of more digits than Python converts
        raise MotionFormatError(f"{what} is not valid JSON ({str(e)[:120]})", path) from None


def _array(value, shape_tail: tuple[int, ...], name: str, path: Path) -> np.ndarray:
    if isinstance(value, list):
        check_declared(len(value), MOTION_FRAMES, f'the number of frames in "{name}"',
                       lambda m: MotionFormatError(m, path), "frames")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError, OverflowError, RecursionError):
        raise MotionFormatError(f'"{name}" must be a list of numeric {shape_tail} entries with the same shape '
                                "in every frame", path) from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise MotionFormatError(f'"{name}" must have shape (frames, {", ".join(map(str, shape_tail))}), '
                                f"got {arr.shape}", path)
    return arr


def read_dance_points(path: str | Path) -> tuple[np.ndarray, dict]:
    """World positions of the 23 points ``(T, 23, 3)`` (centimetres, as stored) and the centre ``(T, 3)``,
    checked; returns ``(points, {"center": ..., "config": ..., "folder": ...})``."""
    folder, file = _folder_and_file(Path(path))
    data = _read_json(file, "skeleton data")
    if not isinstance(data, dict) or "center" not in data or "skeletons" not in data:
        raise MotionFormatError('expected a JSON object with "center" and "skeletons" lists', file)
    center = _array(data["center"], (3,), "center", file)
    points = _array(data["skeletons"], (N_POINTS, 3), "skeletons", file)
    if center.shape[0] != points.shape[0]:
        raise MotionFormatError(f'"center" has {center.shape[0]} frames but "skeletons" has {points.shape[0]}',
                                file)
    length = data.get("length")
    if length is not None and (not isinstance(length, int) or length != points.shape[0]):
        raise MotionFormatError(f'"length" says {length!r} frames but the file holds {points.shape[0]} '
                                "(truncated?)", file)
    if points.shape[0] < MIN_FRAMES:
        raise MotionFormatError(f"the dance has {points.shape[0]} frame(s); at least {MIN_FRAMES} are needed", file)
    with np.errstate(over="ignore", invalid="ignore"):     # overflowing sums are refused just below
        world = points + center[:, None]
    bad = ~np.isfinite(world).all(axis=(1, 2))
    if bad.any():
        raise MotionFormatError(f"{int(bad.sum())} frame(s) hold NaN or infinite positions (first: frame "
                                f"{int(np.argmax(bad))})", file)
    check_values(world, "the dance", lambda m: MotionFormatError(m, file))
    check_declared((points.shape[0] - 1) / SOURCE_FPS, MOTION_SECONDS, "the dance's duration",
                   lambda m: MotionFormatError(m, file), "s")
    config = _read_json(folder / "config.json", "song offset (config.json)", SMALL_FILE_BYTES) \
        if (folder / "config.json").exists() else None
    if config is not None:
        if not isinstance(config, dict) or not isinstance(config.get("start_position"), (int, float)):
            raise MotionFormatError('config.json must hold a numeric "start_position" (25 fps frames of the song)',
                                    folder / "config.json")
        if not 0 <= config["start_position"] <= AUDIO_SECONDS * SOURCE_FPS:     # NaN fails too
            raise MotionFormatError(f'"start_position" must be a song frame up to {int(AUDIO_SECONDS * SOURCE_FPS)} '
                                    f'(an hour at 25 fps) and >= 0, got {config["start_position"]}',
                                    folder / "config.json")
    return world, {"center": center, "config": config, "folder": folder, "file": file}


def _smpl_source(world_cm: np.ndarray) -> np.ndarray:
    """The 23 points plus the derived pelvis, head midpoint and neck, named by :data:`POINT_NAMES`."""
    head = 0.5 * (world_cm[:, 0] + world_cm[:, 1])
    mid_hips = 0.5 * (world_cm[:, 7] + world_cm[:, 16])
    pelvis = mid_hips + PELVIS_FRACTION * (world_cm[:, 2] - mid_hips)
    mid_sh = 0.5 * (world_cm[:, 3] + world_cm[:, 12])
    neck = mid_sh + NECK_FRACTION * (head - mid_sh)
    return np.concatenate([world_cm, pelvis[:, None], head[:, None], neck[:, None]], axis=1)


def load_dance_melody(path: str | Path, fps: float = 30, rigid: bool = True, name: str | None = None) -> MotionClip:
    """A Dance-with-Melody folder (or its ``skeletons.json``) as a :class:`MotionClip` on SMPL22 at ``fps``.

    ``clip.music`` is the song (``audio.mp3``) when the folder has one, and ``meta["music_offset_s"]`` the song
    time of frame 0 (``start_position / 25``); ``meta["style"]`` the dance's style from its folder name, which
    is also the clip's text. With ``rigid`` the clip is refitted onto fixed bone lengths (module docstring).
    """
    world, info = read_dance_points(path)
    folder, file = info["folder"], info["file"]
    check_resampled((world.shape[0] - 1) / SOURCE_FPS, fps, len(POINT_NAMES), lambda m: MotionFormatError(m, file))
    src = _smpl_source(world)
    try:
        smpl, rinfo = retarget_positions(src, POINT_NAMES, JOINT_MAP, up="y", units="cm")
    except RetargetError as e:
        raise MotionFormatError(str(e), file) from None
    times = np.arange(smpl.shape[0]) / SOURCE_FPS
    smpl = resample_linear(times, smpl, output_times(float(times[-1]), fps))
    meta = {"format": "dance_with_melody", "source_fps": SOURCE_FPS, "source_frames": int(world.shape[0]),
            "source_points": N_POINTS, "handedness": "right (16-20 leg and 12-15 arm = SMPL left)", **rinfo}
    if rigid:
        from core.rig import fit_rig
        from core.skeleton import SMPL22
        fit = fit_rig(smpl, SMPL22)
        smpl = fit.positions
        meta.update({"rigid": True, "rig_fit_mean_cm": 100 * fit.error_mean_m, "rig_fit_max_cm": 100 * fit.error_max_m,
                     "bone_lengths_m": np.linalg.norm(fit.offsets, axis=-1).round(5).tolist()})
    smpl, drift = remove_height_drift(smpl, fps)
    meta["height_drift_removed_m"] = drift
    config = info["config"]
    offset = float(config["start_position"]) / SOURCE_FPS if config is not None else None
    song = folder / "audio.mp3"
    style = style_of(folder.name)
    end = config.get("end_position") if config is not None else None
    if isinstance(end, bool) or not isinstance(end, (int, float)) or not abs(end) <= AUDIO_SECONDS * SOURCE_FPS:
        end = None      # absent, or not a frame of a song (NaN, huge): no song span
    span = (float(end) - float(config["start_position"])) / world.shape[0] if isinstance(end, (int, float)) else None
    meta.update({"style": style, "music_offset_s": offset,
                 "song_end_s": float(end) / SOURCE_FPS if isinstance(end, (int, float)) else None,
                 # how much longer the annotated song span is than the motion (mean 1.0076 over the 37 pairs,
                 # docs/data/dance_pairs.md): song time = offset + song_span_scale x motion time
                 "song_span_scale": span if span is not None and 0.97 <= span <= 1.03 else None})
    return MotionClip(positions=smpl.astype(np.float32), fps=float(fps), name=name or folder.name, source=str(file),
                      texts=style_texts(style), music=str(song) if song.is_file() and offset is not None else None,
                      meta=json_safe(meta))


def remove_height_drift(positions: np.ndarray, fps: float, window_s: float = FLOOR_WINDOW_S,
                        smooth_s: float = FLOOR_SMOOTH_S) -> tuple[np.ndarray, float]:
    """Put the feet back on the floor in every part of the dance; returns the positions and the drift removed.

    The capture's height drifts: in ``DANCE_W_1`` the lowest foot rises from 7 cm to 38 cm above the start's
    floor over a minute, with the whole body (a drift of the capture, not a dance on a slope). The floor under
    frame t is taken as the lowest foot point within ``window_s`` around it (ballroom dancers put a foot down at
    least every beat or two), smoothed over ``smooth_s``, so the rise and fall of a step stays while the drift
    goes. Returns the range (max - min) of the floor that was subtracted, in metres.
    """
    feet = [IDX["left_ankle"], IDX["right_ankle"], IDX["left_foot"], IDX["right_foot"]]
    floor = floor_curve(positions, fps, feet, window_s, smooth_s)
    out = np.array(positions, dtype=np.float64, copy=True)
    out[..., 1] -= floor[:, None]
    out[..., 1] -= float(np.quantile(out[:, feet, 1].min(axis=1), 0.005))   # the smoothing leaves an offset
    return out, float(floor.max() - floor.min())


def dance_folders(root: str | Path) -> list[Path]:
    """The dance folders under ``root`` (``DANCE_<style>_<n>``), sorted by style then number."""
    root = Path(root)
    found = [p for p in root.iterdir() if p.is_dir() and FOLDER_RE.match(p.name)] if root.is_dir() else []
    return sorted(found, key=lambda p: (FOLDER_RE.match(p.name).group(1), int(FOLDER_RE.match(p.name).group(2))))
