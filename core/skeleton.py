"""Skeletons: joint names, parents, bones and the left/right symmetry map.

Convention for every motion array in the project: world joint positions ``(N, J, 3)`` in metres,
Y up, the character facing +Z in its rest pose, its left side towards +X (the SMPL convention).
A :class:`Skeleton` travels inside every checkpoint's config (``to_dict``/``from_dict``), so the app
can draw and export whatever skeleton a model was trained on.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# SMPL body joints in the HumanML3D / SMPL order.
SMPL24_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
SMPL24_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

# Offsets of each SMPL joint from its parent in the neutral rest pose (metres, Y up), as used by
# the AIST++/EDGE tooling to run forward kinematics without the SMPL body model.
SMPL24_OFFSETS = np.array([
    [0.0, 0.0, 0.0],
    [0.05858135, -0.08228004, -0.01766408],
    [-0.06030973, -0.09051332, -0.01354254],
    [0.00443945, 0.12440352, -0.03838522],
    [0.04345142, -0.38646945, 0.008037],
    [-0.04325663, -0.38368791, -0.00484304],
    [0.00448844, 0.1379564, 0.02682033],
    [-0.01479032, -0.42687458, -0.037428],
    [0.01905555, -0.4200455, -0.03456167],
    [-0.00226458, 0.05603239, 0.00285505],
    [0.04105436, -0.06028581, 0.12204243],
    [-0.03483987, -0.06210566, 0.13032329],
    [-0.0133902, 0.21163553, -0.03346758],
    [0.07170245, 0.11399969, -0.01889817],
    [-0.08295366, 0.11247234, -0.02370739],
    [0.01011321, 0.08893734, 0.05040987],
    [0.12292141, 0.04520509, -0.019046],
    [-0.11322832, 0.04685326, -0.00847207],
    [0.2553319, -0.01564902, -0.02294649],
    [-0.26012748, -0.01436928, -0.03126873],
    [0.26570925, 0.01269811, -0.00737473],
    [-0.26910836, 0.00679372, -0.00602676],
    [0.08669055, -0.01063603, -0.01559429],
    [-0.0887537, -0.00865157, -0.01010708],
], dtype=np.float64)


def _mirror_map(names: tuple[str, ...]) -> tuple[int, ...]:
    """Index of each joint's left/right counterpart (itself for joints on the midline)."""
    index = {n: i for i, n in enumerate(names)}
    out = []
    for n in names:
        if n.startswith("left_"):
            out.append(index["right_" + n[5:]])
        elif n.startswith("right_"):
            out.append(index["left_" + n[6:]])
        else:
            out.append(index[n])
    return tuple(out)


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree. ``parents[0] == -1``; parents come before their children."""

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    rest_offsets: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        if len(self.joint_names) != len(self.parents):
            raise ValueError(f"skeleton {self.name!r}: {len(self.joint_names)} names but {len(self.parents)} parents")
        if self.parents[0] != -1:
            raise ValueError(f"skeleton {self.name!r}: joint 0 must be the root (parent -1)")
        for j, p in enumerate(self.parents[1:], start=1):
            if not 0 <= p < j:
                raise ValueError(f"skeleton {self.name!r}: joint {self.joint_names[j]!r} has parent {p}; "
                                 "parents must come before their children")

    # --- structure -------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """(parent, child) pairs, one per non-root joint."""
        return tuple((p, j) for j, p in enumerate(self.parents) if p >= 0)

    @property
    def mirror(self) -> tuple[int, ...]:
        """``mirror[j]``: the joint on the other side (delta in the paper's symmetry loss)."""
        return _mirror_map(self.joint_names)

    @property
    def symmetric_bone_pairs(self) -> tuple[tuple[int, int], ...]:
        """Pairs of bone indices (into ``bones``) that mirror each other, left bone first."""
        m = self.mirror
        bone_index = {b: i for i, b in enumerate(self.bones)}
        pairs = []
        for i, (p, c) in enumerate(self.bones):
            if self.joint_names[c].startswith("left_"):
                k = bone_index.get((m[p], m[c]))
                if k is not None and k != i:
                    pairs.append((i, k))
        return tuple(pairs)

    def index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"skeleton {self.name!r} has no joint {name!r}") from None

    @property
    def foot_joints(self) -> tuple[int, ...]:
        """Joints that touch the floor (ankles and toes), for contact and skating metrics."""
        wanted = ("left_ankle", "right_ankle", "left_foot", "right_foot")
        return tuple(self.joint_names.index(n) for n in wanted if n in self.joint_names)

    def joint_group(self, group: str) -> tuple[int, ...]:
        """Named joint subsets used by editing masks: 'legs', 'arms', 'root', 'torso', 'all'."""
        names = self.joint_names
        if group == "all":
            return tuple(range(self.n_joints))
        if group == "root":
            return (0,)
        keys = {
            "legs": ("hip", "knee", "ankle", "foot"),
            "arms": ("collar", "shoulder", "elbow", "wrist", "hand"),
            "torso": ("spine", "neck", "head"),
        }.get(group)
        if keys is None:
            raise KeyError(f"unknown joint group {group!r}; choose legs, arms, torso, root or all")
        return tuple(i for i, n in enumerate(names) if any(k in n for k in keys))

    # --- geometry --------------------------------------------------------------------------
    def bone_lengths(self, positions: np.ndarray) -> np.ndarray:
        """``(..., J, 3)`` positions -> ``(..., n_bones)`` lengths."""
        p = np.asarray(positions)
        parent = np.array([b[0] for b in self.bones])
        child = np.array([b[1] for b in self.bones])
        return np.linalg.norm(p[..., child, :] - p[..., parent, :], axis=-1)

    def mirror_positions(self, positions: np.ndarray) -> np.ndarray:
        """Reflect a motion through the YZ plane (x -> -x) and swap left and right joints."""
        p = np.array(positions, copy=True)
        p[..., 0] *= -1
        return p[..., list(self.mirror), :]

    # --- serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"name": self.name, "joint_names": list(self.joint_names), "parents": list(self.parents)}
        if self.rest_offsets is not None:
            d["rest_offsets"] = np.asarray(self.rest_offsets).tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Skeleton:
        try:
            offsets = d.get("rest_offsets")
            return cls(
                name=str(d["name"]),
                joint_names=tuple(d["joint_names"]),
                parents=tuple(int(p) for p in d["parents"]),
                rest_offsets=None if offsets is None else np.asarray(offsets, dtype=np.float64),
            )
        except KeyError as e:
            raise ValueError(f"skeleton description lacks the key {e.args[0]!r}") from None


SMPL24 = Skeleton("smpl24", SMPL24_NAMES, SMPL24_PARENTS, SMPL24_OFFSETS)
SMPL22 = Skeleton("smpl22", SMPL24_NAMES[:22], SMPL24_PARENTS[:22], SMPL24_OFFSETS[:22])

_BUILTIN = {"smpl22": SMPL22, "smpl24": SMPL24}


def get_skeleton(name: str) -> Skeleton:
    try:
        return _BUILTIN[name]
    except KeyError:
        raise KeyError(f"unknown skeleton {name!r}; built in: {', '.join(_BUILTIN)}") from None
