"""One entry point for every motion file: ``load_motion(path, fps=30)`` -> :class:`MotionClip` on SMPL22.

Dispatch, by extension and then by content:

===========================  ===========================================================
``.txt`` / ``.json``          DeepMimic clip (a JSON object with "Frames")
``.bvh``                      BVH (any rig with a recognised joint naming)
``.amc`` (``asf=`` optional)  CMU/Acclaim motion; the ``.asf`` skeleton of the same stem,
                              or the only ``.asf`` in the folder, unless ``asf=`` names one
``.asf`` (``amc=`` required)  the same, named from the skeleton side
``.npy``                      joint positions ``(T, J, 3)``; see :mod:`core.data.positions_npy`
``.pkl``                      an AIST++ motion file (``smpl_poses``/``smpl_trans``/``smpl_scaling``)
a folder / ``skeletons.json``  a Dance-with-Melody dance (``skeletons.json`` + ``config.json`` + song);
                              see :mod:`core.data.dance_melody`
===========================  ===========================================================

Every loader raises :class:`MotionFormatError` (:mod:`core.data.format_error`, importable from here too) for
a malformed file. Each format's module is imported only when a file of that format is read.
"""
from __future__ import annotations

from pathlib import Path

from core.data.clip import MotionClip
from core.data.format_error import MotionFormatError

__all__ = ["MotionFormatError", "load_motion"]


# --- dispatcher ------------------------------------------------------------------------------------
def _sniff_json_frames(path: Path) -> bool:
    with open(path, "rb") as f:
        head = f.read(4096).decode("utf-8", errors="replace").lstrip()
    return head.startswith("{") and '"Frames"' in head


def load_motion(path: str | Path, fps: float = 30, **kw) -> MotionClip:
    """Load any supported motion file as a :class:`MotionClip` on SMPL22 at ``fps`` frames per second.

    Keyword arguments go to the format's loader (e.g. ``asf=`` for AMC, ``joint_names=``/``source_fps=``
    for ``.npy``, ``joint_map=``/``units=`` for BVH).
    """
    path = Path(path)
    if path.is_dir() and (path / "skeletons.json").is_file() or path.name == "skeletons.json" and path.is_file():
        from core.data.dance_melody import load_dance_melody
        return load_dance_melody(path, fps=fps, **kw)
    if not path.is_file():
        raise FileNotFoundError(f"motion file not found: {path}")
    ext = path.suffix.lower()
    if ext in (".txt", ".json"):
        if not _sniff_json_frames(path):
            raise MotionFormatError("not a DeepMimic clip: expected a JSON object with a \"Frames\" list", path, 1)
        from core.data.deepmimic import load_deepmimic
        return load_deepmimic(path, fps=fps, **kw)
    if ext == ".bvh":
        from core.data.bvh import load_bvh
        return load_bvh(path, fps=fps, **kw)
    if ext == ".amc":
        from core.data.asf_amc import load_asf_amc
        return load_asf_amc(kw.pop("asf", None), path, fps=fps, **kw)
    if ext == ".asf":
        amc = kw.pop("amc", None)
        if amc is None:
            raise MotionFormatError("an .asf file is a skeleton only; pass amc= with the motion file", path)
        from core.data.asf_amc import load_asf_amc
        return load_asf_amc(path, amc, fps=fps, **kw)
    if ext == ".npy":
        from core.data.positions_npy import load_positions_npy
        return load_positions_npy(path, fps=fps, **kw)
    if ext == ".pkl":
        from core.data.aistpp import load_aistpp_motion
        return load_aistpp_motion(path, fps=fps, **kw)
    raise MotionFormatError(f"unsupported motion file type {ext!r}; supported: .txt/.json (DeepMimic), .bvh, "
                            ".amc/.asf, .npy (joint positions), .pkl (AIST++)", path)

