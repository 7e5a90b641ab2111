"""AIST++ dance motions (``motions/<seq>.pkl``) and the official cross-modal splits -> SMPL22.

Layout of an AIST++ root::

    motions/<seq>.pkl          dict: smpl_poses (N, 72) axis-angle, smpl_trans (N, 3), smpl_scaling (1,); 60 fps
    splits/crossmodal_train.txt, crossmodal_val.txt, crossmodal_test.txt, ignore_list.txt
    music/<music id>.wav       e.g. gBR_sBM_cAll_d04_mBR0_ch01 -> music mBR0

The motion files are the dataset's own format, a Python pickle: this module reads them with ``pickle`` and
nothing else in the project does (checkpoints are safetensors). The unpickler is restricted to builtins
and numpy arrays, so a motion file cannot run code.

Joints: forward kinematics over SMPL's kinematic tree with the standard neutral rest offsets
(``SMPL24.rest_offsets``); world positions follow the AIST++ API, ``FK(poses) + smpl_trans / smpl_scaling``
(the translation is stored at the capture's scale). Poses are resampled by slerp before FK. SMPL24's hands
are dropped for SMPL22; the motion is Y-up, metres.
"""
from __future__ import annotations

import io
import pickle
import re
from pathlib import Path

import numpy as np

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError
from core.data.retarget import RetargetError, output_times, retarget_positions
from core.data.rotations import axis_angle_to_quat, quat_to_matrix, resample_linear, resample_quats
from core.io.plain_json import json_safe
from core.limits import (
    MOTION_FRAMES,
    MOTION_SECONDS,
    PICKLE_BYTES,
    check_declared,
    check_file_size,
    check_resampled,
    check_values,
)
from core.skeleton import SMPL22, SMPL24

SOURCE_FPS = 60.0
GENRES = {"BR": "break", "PO": "pop", "LO": "lock", "MH": "middle hip-hop", "LH": "LA style hip-hop",
          "HO": "house", "WA": "waack", "KR": "krump", "JS": "street jazz", "JB": "ballet jazz"}
_MUSIC_RE = re.compile(r"(?:^|_)(m[A-Z]{2}\d+)(?:_|$)")
_SPLITS = ("train", "val", "test")


class _NumpyOnlyUnpickler(pickle.Unpickler):
    """Unpickles plain containers and numpy arrays only (what AIST++ motion files hold)."""

    _ALLOWED = {
        ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
        ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"), ("builtins", "slice"),
    }

    def find_class(self, module, name):
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in an AIST++ motion file")


def read_aistpp_pickle(path: str | Path) -> dict:
    """The dict of an AIST++ motion ``.pkl`` (restricted unpickling, see the module docstring)."""
    path = Path(path)
    check_file_size(path, PICKLE_BYTES, "the motion pickle", lambda m: MotionFormatError(m, path))
    try:
        # read whole (bounded above) so a length the pickle declares can never make a read allocate it
        blob = path.read_bytes()
    except OSError as e:
        raise MotionFormatError(f"cannot read the file ({e.strerror or e})", path) from None
    try:
        data = _NumpyOnlyUnpickler(io.BytesIO(blob), encoding="latin1").load()
    except MemoryError:
        raise MotionFormatError("not a readable AIST++ motion pickle (it declares impossibly large contents)",
                                path) from None
    except Exception as e:  # noqa: BLE001 - any failure of the restricted unpickler means a damaged file
        raise MotionFormatError(f"not a readable AIST++ motion pickle ({type(e).__name__}: {str(e)[:120]})",
                                path) from None
    if not isinstance(data, dict):
        raise MotionFormatError(f"an AIST++ motion file holds a dict, found {type(data).__name__}", path)
    return data


def music_id(seq_name: str) -> str:
    """The music id in a sequence name: "gBR_sBM_cAll_d04_mBR0_ch01" -> "mBR0"."""
    m = _MUSIC_RE.search(seq_name)
    if m is None:
        raise ValueError(f"AIST++ sequence name {seq_name!r} has no music id (like mBR0)")
    return m.group(1)


def smpl_forward_kinematics(poses: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """``(N, 24, 4)`` local quaternions (or ``(N, 72)`` axis-angle) and ``(N, 3)`` root translation ->
    ``(N, 24, 3)`` SMPL24 joint positions with the neutral rest offsets."""
    q = poses if poses.ndim == 3 else axis_angle_to_quat(poses.reshape(len(poses), 24, 3))
    rot = quat_to_matrix(q)
    off = SMPL24.rest_offsets
    pos = np.zeros(rot.shape[:2] + (3,))
    glob = np.zeros(rot.shape)
    for j, p in enumerate(SMPL24.parents):
        if p < 0:
            pos[:, j] = trans
            glob[:, j] = rot[:, j]
        else:
            pos[:, j] = pos[:, p] + np.einsum("nij,j->ni", glob[:, p], off[j])
            glob[:, j] = glob[:, p] @ rot[:, j]
    return pos


def _array(data: dict, key: str, path: Path, shape_tail: tuple) -> np.ndarray:
    if key not in data:
        raise MotionFormatError(f"the motion lacks {key!r} (keys: {', '.join(map(str, data))})", path)
    v = data[key]
    if isinstance(v, np.ndarray) and v.dtype.kind not in "biuf":
        raise MotionFormatError(f"{key!r} holds {v.dtype}, not numbers", path)
    try:
        with np.errstate(all="ignore"):     # e.g. a huge integer cast: refused below as not finite
            a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError, OverflowError, RecursionError):
        raise MotionFormatError(f"{key!r} is not numeric", path) from None
    if a.shape[1:] != shape_tail and shape_tail:
        raise MotionFormatError(f"{key!r} has shape {a.shape}; expected (frames, {shape_tail[0]})", path)
    check_values(a, repr(key), lambda m: MotionFormatError(m, path))
    return a


def load_aistpp_motion(path: str | Path, fps: float = 30, music_dir: str | Path | None = None,
                       name: str | None = None) -> MotionClip:
    """One AIST++ motion file as a :class:`MotionClip` on SMPL22 at ``fps``.

    ``music`` is ``<music_dir>/<music id>.wav`` (default ``<root>/music`` with root the folder above
    ``motions/``) when that file exists, else None; ``meta['music_id']`` always holds the id."""
    path = Path(path)
    data = read_aistpp_pickle(path)
    poses = _array(data, "smpl_poses", path, (72,))
    trans = _array(data, "smpl_trans", path, (3,))
    scaling = _array(data, "smpl_scaling", path, ()).reshape(-1)
    if poses.shape[0] == 0:
        raise MotionFormatError("the motion has zero frames", path)
    if trans.shape[0] != poses.shape[0]:
        raise MotionFormatError(f"smpl_trans has {trans.shape[0]} frames but smpl_poses {poses.shape[0]}", path)
    if scaling.size != 1 or not scaling[0] >= 1e-6:     # the translation is divided by it
        raise MotionFormatError(f"smpl_scaling must be one positive number, got {scaling.tolist()}", path)
    def fail(m):
        return MotionFormatError(m, path)
    check_declared(poses.shape[0], MOTION_FRAMES, "the frame count", fail, "frames")
    check_declared((poses.shape[0] - 1) / SOURCE_FPS, MOTION_SECONDS, "the motion's duration", fail, "s")
    check_resampled((poses.shape[0] - 1) / SOURCE_FPS, fps, 24, fail)
    times = np.arange(poses.shape[0]) / SOURCE_FPS
    t_out = output_times(float(times[-1]), fps)
    quats = resample_quats(times, axis_angle_to_quat(poses.reshape(-1, 24, 3)), t_out)
    root = resample_linear(times, trans / scaling[0], t_out)
    pos24 = smpl_forward_kinematics(quats, root)
    try:
        smpl, info = retarget_positions(pos24[:, :22], SMPL22.joint_names, {n: n for n in SMPL22.joint_names},
                                        up="y", units="m")
    except RetargetError as e:
        raise MotionFormatError(str(e), path) from None
    seq = name or path.stem
    meta = {"format": "aistpp", "source_fps": SOURCE_FPS, "source_frames": int(poses.shape[0]), "source_joints": 24,
            "source_duration_s": float(times[-1]), "smpl_scaling": float(scaling[0]), **info}
    texts: list[str] = []
    music = None
    try:
        mid = music_id(seq)
    except ValueError:
        mid = None
    if mid is not None:
        meta["music_id"] = mid
        genre = GENRES.get(mid[1:3])
        if genre:
            meta["genre"] = genre
            texts = [f"a person dances {genre}", f"someone dancing {genre} to music", "a person dances"]
        folder = Path(music_dir) if music_dir is not None else path.parent.parent / "music"
        wav = folder / f"{mid}.wav"
        music = str(wav) if wav.is_file() else None
    return MotionClip(positions=smpl, fps=float(fps), name=seq, source=str(path), texts=texts, music=music,
                      meta=json_safe(meta))


class AISTPPDataset:
    """An AIST++ folder: ``split('train'|'val'|'test')`` -> sequence names, ``load(name)`` -> MotionClip."""

    def __init__(self, root: str | Path, music_dir: str | Path | None = None):
        self.root = Path(root)
        if not (self.root / "motions").is_dir():
            raise FileNotFoundError(f"AIST++ root {self.root} has no motions/ folder")
        self.music_dir = Path(music_dir) if music_dir is not None else self.root / "music"

    def _list(self, filename: str) -> list[str]:
        for folder in (self.root / "splits", self.root):
            f = folder / filename
            if f.is_file():
                return [ln.strip().removesuffix(".pkl") for ln in f.read_text(encoding="utf-8").splitlines()
                        if ln.strip() and not ln.lstrip().startswith("#")]
        return []

    def ignored(self) -> set[str]:
        """Sequences the AIST++ authors flag as bad (``ignore_list.txt``)."""
        return set(self._list("ignore_list.txt"))

    def split(self, name: str) -> list[str]:
        """Sequence names of a cross-modal split ('train', 'val', 'test'), without the ignored ones."""
        key = name.removeprefix("crossmodal_")
        if key not in _SPLITS:
            raise ValueError(f"unknown AIST++ split {name!r}; use train, val or test")
        fname = f"crossmodal_{key}.txt"
        if not any((d / fname).is_file() for d in (self.root / "splits", self.root)):
            raise FileNotFoundError(f"split file {fname} not found in {self.root / 'splits'}")
        bad = self.ignored()
        return [s for s in self._list(fname) if s not in bad]

    def motion_path(self, seq_name: str) -> Path:
        return self.root / "motions" / f"{seq_name}.pkl"

    def music_path(self, seq_name: str) -> Path:
        """Where the sequence's song should be (it may be absent on disk)."""
        return self.music_dir / f"{music_id(seq_name)}.wav"

    def load(self, seq_name: str, fps: float = 30) -> MotionClip:
        path = self.motion_path(seq_name)
        if not path.is_file():
            raise FileNotFoundError(f"AIST++ motion {seq_name!r} not found at {path}")
        return load_aistpp_motion(path, fps=fps, music_dir=self.music_dir, name=seq_name)
