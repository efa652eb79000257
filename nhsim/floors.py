"""Floors other than the scene's uniform one: friction patches and a slope (``--floor``).

A patch is a 1 mm mat on the floor with its own friction: a box whose top is 1 mm above the floor
plane that touches the wheels only, through explicit contact pairs with the mat's friction and the
floor's condim and contact softness. A wheel on it touches the mat alone (the plane is 1 mm away,
beyond contact); the casters pass through it and stay on the plane (a mat they had to climb pushed
them back and spun the wheels 16 cm before the mat).
A slope tilts gravity (the floor stays the model's x-y plane, so poses, the ideal model and the
planners are unchanged): ``slope=DEG[,HEADING]`` rises by DEG degrees towards the world heading
HEADING (degrees from +x, default 0).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import mujoco
import numpy as np

from nhsim.params import float_from_text

__all__ = ["MAX_EXTENT", "Patch", "Slope", "Floor", "parse_floor", "apply_floor", "add_mats", "friction_under",
           "floor_values",
           "without_mats", "MAT_PREFIX"]

MAT = 0.001  # m: a patch's thickness
# m: the farthest a patch's edge may lie from the origin. A mat is a box as large as the patch, and
# MuJoCo's box-wheel collision loses precision with the box's size: measured on nhsim's DDR at rest
# on a centred square mat, the contact normal tilts 8e-8 rad at a half-size of 1e4 m, 4e-6 at 1e6,
# 0.06 at 1e11, and at 1e13 the wheels no longer touch the mat at all (while metrics, which test
# the wheels' positions, say they are on it).
MAX_EXTENT = 1e4
MAT_PREFIX = "floor_patch_"  # a patch's mat geom is named MAT_PREFIX + its index


@dataclasses.dataclass(frozen=True)
class Patch:
    """A rectangle [x0, x1] x [y0, y1] (m) of friction coefficient mu."""

    x0: float
    y0: float
    x1: float
    y1: float
    mu: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return (xy[..., 0] >= self.x0) & (xy[..., 0] <= self.x1) & (xy[..., 1] >= self.y0) & (xy[..., 1] <= self.y1)


@dataclasses.dataclass(frozen=True)
class Slope:
    """Uphill by ``degrees`` towards world heading ``heading`` (degrees from +x)."""

    degrees: float
    heading: float = 0.0

    def gravity(self, g: float) -> np.ndarray:
        a, h = math.radians(self.degrees), math.radians(self.heading)
        return np.array([-g * math.sin(a) * math.cos(h), -g * math.sin(a) * math.sin(h), -g * math.cos(a)])


@dataclasses.dataclass(frozen=True)
class Floor:
    patches: tuple[Patch, ...] = ()
    slope: Slope | None = None


def _numbers(text: str, item: str, counts: Sequence[int]) -> list[float]:
    try:
        values = [float_from_text(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise ValueError(f"--floor {item} takes {' or '.join(map(str, counts))} numbers separated by commas, "
                         f"got {text!r}")
    return values


def parse_floor(items: Sequence[str]) -> Floor:
    """``patch=x0,y0,x1,y1,mu`` (any number) and ``slope=DEG[,HEADING]`` (at most one) to a Floor;
    ValueError in one line for anything else (a patch corner beyond :data:`MAX_EXTENT` included)."""
    patches, slope = [], None
    for item in items:
        kind, sep, text = item.partition("=")
        if kind == "patch" and sep:
            x0, y0, x1, y1, mu = _numbers(text, "patch", (5,))
            if max(abs(x0), abs(y0), abs(x1), abs(y1)) > MAX_EXTENT:
                raise ValueError(f"--floor patch corners must lie within {MAX_EXTENT:g} m of the origin in x and y "
                                 f"(MuJoCo's wheel-mat contact loses precision beyond), got {text!r}")
            if not (x1 > x0 and y1 > y0 and mu > 0):
                raise ValueError(f"--floor patch needs x0 < x1, y0 < y1 and mu > 0, got {text!r}")
            patch = Patch(x0, y0, x1, y1, mu)
            for other in patches:
                if patch.x0 < other.x1 and other.x0 < patch.x1 and patch.y0 < other.y1 and other.y0 < patch.y1:
                    raise ValueError(f"--floor patches must not overlap: {text!r} overlaps an earlier one")
            patches.append(patch)
        elif kind == "slope" and sep:
            if slope is not None:
                raise ValueError("--floor takes one slope")
            values = _numbers(text, "slope", (1, 2))
            if not 0 <= values[0] < 90:
                raise ValueError(f"--floor slope takes degrees in [0, 90), got {values[0]:g}")
            slope = Slope(*values)
        else:
            raise ValueError(f"--floor takes patch=x0,y0,x1,y1,mu or slope=DEG[,HEADING], got {item!r}")
    return Floor(tuple(patches), slope)


def apply_floor(spec: mujoco.MjSpec, floor: Floor, *, floor_geom: mujoco.MjsGeom | None,
                wheel_geoms: Sequence[mujoco.MjsGeom], robot: str) -> None:
    """Adds the patches as mats beside the scene's floor geom, in contact with the wheels, and tilts
    gravity, in place.

    A contact ``<pair>`` names its geoms: an unnamed wheel geom is given a name here
    (``nhsim_wheel``, ``nhsim_wheel_2``, ...: :func:`nhsim.elements.ensure_name`). This spec is
    nhsim's working copy, and no label shows it: a user's description rebuilt on the compiled
    model keeps the labels of the user's own file (``geom #N``;
    :meth:`nhsim.mjcf_ddr.DDRDescription.labelled_as`).

    Args:
      spec: The scene.
      floor: The patches and slope.
      floor_geom: The scene's floor geom (its condim and contact softness go to the patches), or
        None for a scene without a floor.
      wheel_geoms: The wheels' collision geoms, which the mats touch.
      robot: The robot's name, for messages.

    Raises:
      ValueError: patches or a slope for a scene without a floor.
    """
    if not floor.patches and floor.slope is None:
        return
    if floor_geom is None:
        raise ValueError(f"the {robot} has no floor: --floor applies to robots on one")
    from nhsim.elements import ensure_name

    base = floor_geom
    wheels = [ensure_name(spec, g, stem="nhsim_wheel") for g in wheel_geoms] if floor.patches else []
    for name, p in add_mats(spec, floor.patches):
        for wheel in wheels:
            pair = spec.add_pair(name=f"{name}_{wheel}", geomname1=name, geomname2=wheel)
            pair.condim, pair.solref, pair.solimp = base.condim, base.solref, base.solimp
            pair.friction = [p.mu, p.mu, 0.0, 0.0, 0.0]
    if floor.slope is not None:
        spec.option.gravity = floor.slope.gravity(float(np.linalg.norm(spec.option.gravity)))


def add_mats(spec: mujoco.MjSpec, patches: Sequence[Patch]) -> list[tuple[str, Patch]]:
    """Adds each patch's mat to the world body, touching nothing yet (the video draws them as they
    are; :func:`apply_floor` pairs them with the wheels); returns (mat name, patch) of each."""
    out = []
    for i, p in enumerate(patches):
        name = f"{MAT_PREFIX}{i}"
        mat = spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                      size=[(p.x1 - p.x0) / 2, (p.y1 - p.y0) / 2, MAT / 2],
                                      pos=[(p.x0 + p.x1) / 2, (p.y0 + p.y1) / 2, MAT / 2])
        mat.contype = mat.conaffinity = 0  # only the pairs apply_floor adds
        mat.rgba = [0.55, 0.8, 1.0, 0.6] if p.mu < 0.3 else [0.8, 0.6, 0.4, 0.6]
        out.append((name, p))
    return out


def friction_under(floor: Floor, base, xy: np.ndarray) -> np.ndarray:
    """The friction coefficient at points (..., 2) (m): a patch's where one holds the point, else the
    floor's ``base``: a number, or one per wheel (the points' second-to-last axis; None as NaN), as
    :meth:`nhsim.robots.Robot.floor_friction` gives it."""
    if np.ndim(base) == 0:
        out = np.full(xy.shape[:-1], float(base))
    else:
        out = np.array(np.broadcast_to(np.array(base, dtype=float), xy.shape[:-1]))
    for p in floor.patches:
        out[p.contains(xy)] = p.mu
    return out


def without_mats(model: mujoco.MjModel) -> mujoco.MjModel:
    """The model with its patch mats lowered 1 m under the floor, a copy (the model itself if it has
    none): what the wheels touch at rest is then the floor itself, wherever the robot starts."""
    import copy

    mats = [g for g in range(model.ngeom) if (model.geom(g).name or "").startswith(MAT_PREFIX)]
    if not mats:
        return model
    out = copy.deepcopy(model)
    out.geom_pos[mats, 2] -= 1.0
    return out


def floor_values(floor: Floor) -> dict:
    """The floor for metrics.json: its patches [x0, y0, x1, y1, mu] and slope (degrees, heading)."""
    return {"floor_patches": [[p.x0, p.y0, p.x1, p.y1, p.mu] for p in floor.patches],
            "slope_deg": None if floor.slope is None else floor.slope.degrees,
            "slope_heading_deg": None if floor.slope is None else floor.slope.heading}
