"""Read the 3D view's scene through its public ``plotter`` (pyvista's own API: actors by name, their mappers
and datasets), so the viewport keeps no accessors that only tests would call."""
from __future__ import annotations

import numpy as np


def actor(vp, name: str):
    return vp.plotter.renderer.actors[name]


def mesh(vp, name: str):
    """The ``pyvista`` dataset drawn by the actor ``name`` ("bones", "joints", "shadow", "trail", "ghost_0")."""
    return actor(vp, name).mapper.dataset


def ghost_actors(vp) -> list:
    """The pooled ghost actors in pool order."""
    actors = vp.plotter.renderer.actors
    return [actors[f"ghost_{i}"] for i in range(sum(1 for n in actors if n.startswith("ghost_")))]


def visible_ghosts(vp) -> int:
    return sum(bool(a.GetVisibility()) for a in ghost_actors(vp))


def bone_rgba(vp) -> np.ndarray:
    """``(n_bones, 4)`` uint8 colours the bone mapper gives each bone now (VTK's own mapping)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    bones = mesh(vp, "bones")
    rgba = vtk_to_numpy(actor(vp, "bones").mapper.MapScalars(bones, 1.0)).reshape(bones.n_cells, -1)
    if rgba.shape[1] == 3:
        rgba = np.column_stack([rgba, np.full(len(rgba), 255, np.uint8)])
    return rgba.astype(np.uint8)


def scalar_bar_titles(vp) -> list[str]:
    return list(vp.plotter.scalar_bars.keys())
