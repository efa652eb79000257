"""Frames of a recorded run from MuJoCo's offscreen ``Renderer``, with the plan drawn into the scene.

Two halves:

* :func:`plan_frames` (numpy and MuJoCo's kinematics, no GL, any process): turns a
  :class:`~nhsim.results.RunResult` into a :class:`FramePlan`, everything a frame needs: the
  configuration of the run's plant at each frame time, the ideal plan's path, the reference, the
  driven trail, the goal, the camera.
* :class:`FrameRenderer` (a render worker, which owns one GL context): draws frame ``k`` of a
  plan. The robot is MuJoCo's own model at the recorded ``qpos``; the paths, the trail, the goal
  and the "ideal robot now" (wire boxes and a footprint at the ideal plant's ``qpos``) are user
  geoms added to the ``MjvScene`` after ``mjv_updateScene``; the text overlay and legend are
  MuJoCo's ``mjr_overlay``/``mjr_label``/``mjr_rectangle`` in the same GL context, drawn before
  the pixels are read (no drawing on pixels afterwards).

A scene without a floor (the hopper of Example 14.8, in flight in the vertical x-z plane) has
nothing on the floor to draw: its frames come from a fixed camera at the side, looking along +y
and framing the robot over the whole run (both plants), with the ideal plant's configuration as
wire boxes and an overlay of the body angle theta against the zero-momentum constraint's
prediction along the shape path taken.

Nothing here touches the simulation: frames are drawn from the recorded trajectory only.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from nhsim.floors import Patch, add_mats
from nhsim.models import ROBOTS, load_spec

__all__ = ["CAMERAS", "COLORS", "FramePlan", "FrameRenderer", "font_scale", "frame_times", "plan_frames", "readout",
           "simplify_path"]

CAMERAS = ("follow", "overhead")
SIDE = "side"  # the camera of a floorless scene, whichever of CAMERAS was asked (see plan_frames)

# Displayed RGB of each drawn element (the legend's swatches are exactly these); the tests look
# for the ideal path's pixels by their colour.
COLORS = {
    "ideal": (0.10, 0.40, 1.00),      # the ideal no-slip plan's path (blue)
    "ghost": (0.00, 0.22, 0.75),      # the ideal robot at the current time: wire boxes (dark blue)
    "reference": (0.22, 0.22, 0.22),  # the planner's reference, where it has one (dark grey, under the plan)
    "driven": (1.00, 0.45, 0.00),     # the trail actually driven by the run's plant (orange)
    "goal": (1.00, 0.75, 0.00),       # the goal pose: disc and heading arrow (gold)
}
# The lights give a floor-lying geom about 1.15 times its rgba (measured on the ideal path in both
# views: rgba (0.10, 0.40, 1.00) came out as (23, 90, 226)/255 at gain 1), so the rgba is the
# displayed colour divided by that.
LIGHT_GAIN = 1.15
GHOST_ALPHA = 0.3
GHOST_SCALE = 1.04  # wire boxes a little outside the geoms they outline, so lines never hide in faces
GHOST_MIN_SIZE = 0.05  # m: smaller geoms (casters) are left out of the ghost

# Follow camera: looks at the chassis' subtree centre of mass from a fixed distance and direction.
FOLLOW_BODY = "chassis"
FOLLOW_DISTANCE = 3.2   # m
FOLLOW_ELEVATION = -32.0  # deg
FOLLOW_RIBBON = 0.022   # m, width of the ideal path on the floor
TITLE_MIN_WIDTH = 560  # pixels: narrower frames leave the title out (it would cover the top-left box)
OVERHEAD_FILL = (0.92, 0.62)  # fraction of the frame's (width, height) the overhead view fills
SIDE_MARGIN = 0.05      # m, around the robot's extent over the run in the side view
BACKDROP_DEPTH = 0.6    # m, behind the plane of motion (y = 0): the side view's checkered wall
BACKDROP_CELL = 0.1     # m, its squares: a scale for the robot's size and angle
SIMPLIFY_TOL = 1e-3     # m, largest distance of a drawn path from the recorded one
MAX_SEGMENTS = 1500     # per path; the tolerance grows until a path fits


def scene_of(metrics: dict) -> str:
    """What a run's video loads (:func:`scene_spec`): the robot's name, or a user's MJCF or URDF file."""
    return metrics.get("robot_model", {}).get("source") or metrics["robot"]


def urdf_of(metrics: dict) -> dict | None:
    """A URDF robot's build as metrics.json records it (``robot_model.urdf``), or None."""
    return metrics.get("robot_model", {}).get("urdf")


def scene_spec(robot: str, *, urdf: dict | None = None, friction: float | None = None) -> mujoco.MjSpec:
    """The scene a video draws, as an MjSpec with nhsim's rate loop (what the run's qpos indexes).

    Args:
      robot: A robot name, or a user's MJCF file (:func:`nhsim.load_spec`).
      urdf: A URDF robot's build record (metrics.json's ``robot_model.urdf``): the robot is built
        again from its file with the same wheels, torque limit and package path
        (:func:`nhsim.urdf.build`), in place of loading ``robot``.
      friction: The floor's friction for one of nhsim's robots (a user's file is drawn as written).

    Raises:
      ValueError: one line: what :func:`nhsim.load_spec` or :func:`nhsim.urdf.build` refuses.
    """
    if urdf is None:
        return load_spec(robot, friction=friction if robot in ROBOTS else None)
    from nhsim import rate_loop
    from nhsim.urdf import build

    # The wheels as built: the same build as the run's, without finding them again.
    spec, _ = build(urdf["path"], wheels=tuple(urdf["wheels"]), torque_limit=urdf["torque_limit_nm"],
                    package_path=tuple(urdf["package_path"]))
    return rate_loop.add_to(spec)


@dataclasses.dataclass(frozen=True)
class FramePlan:
    """Everything needed to draw the frames of one run's video (picklable, numpy only).

    Attributes:
      robot: Robot name, or a user's MJCF or URDF file (:func:`scene_spec`).
      friction: Wheel-floor friction of the run (the model is compiled with it): one number, or a
        list (right, left; None for a wheel off the floor) where a user's wheels mix differently
        with the floor (metrics.json's ``friction``); None for a scene without a floor.
      width: Frame width (pixels).
      height: Frame height (pixels).
      camera: "follow", "overhead" or "side" (a floorless scene's, fixed).
      t: (K,) frame times (s).
      qpos: (K, nq) configuration of the run's plant at each frame (linear interpolation of the
        record; quaternions are normalized when drawn).
      qpos_ideal: (K, nq) the ideal plant's configuration at each frame.
      drift: (K,) distance between the two robots' axle midpoints (m); in the side view, between
        the two torsos.
      ideal_path: (M, 2) vertices of the whole ideal plan's path (m); (0, 2) in the side view.
      reference_path: (R, 2) vertices of the reference path, or None.
      trail: (P, 2) vertices of the whole driven path (m); (0, 2) in the side view.
      trail_count: (K,) number of trail vertices already driven at each frame.
      position: (K, 2) the driven robot's axle midpoint at each frame (the trail's tip); in the
        side view the torso's (x, z) relative to its start.
      goal: (3,) goal pose [x, y, theta], or None.
      ribbon: Width of the drawn paths on the floor (m); 0 in the side view.
      view: Free-camera [lookat x, lookat y, distance, azimuth, elevation] (m, deg) for
        "overhead"; for "follow", [0, 0, distance, azimuth, elevation], lookat on the robot; for
        "side", [lookat x, lookat z, distance, 90, 0], lookat in the plane y = 0.
      title: Top-right overlay text.
      plant: The run's plant ("mujoco" or "ideal"), named in the legend.
      angles: (K, 2) in the side view, the body angle theta of the run and the constraint's
        prediction of it along the shape path taken (rad); None on the floor.
      patches: The floor's friction patches [x0, y0, x1, y1, mu], drawn as mats.
      wheel_friction: (K, wheels) the friction under each wheel at each frame (the last sample at
        or before it), where the run recorded it (a floor with patches); else None.
      urdf: A URDF robot's build record (metrics.json's ``robot_model.urdf``), which
        :func:`scene_spec` builds the scene from again; None otherwise.
    """

    robot: str
    friction: float | list[float | None] | None
    width: int
    height: int
    camera: str
    t: np.ndarray
    qpos: np.ndarray
    qpos_ideal: np.ndarray
    drift: np.ndarray
    ideal_path: np.ndarray
    reference_path: np.ndarray | None
    trail: np.ndarray
    trail_count: np.ndarray
    position: np.ndarray
    goal: np.ndarray | None
    ribbon: float
    view: np.ndarray
    title: str
    plant: str
    angles: np.ndarray | None = None
    patches: tuple = ()  # the floor's friction patches [x0, y0, x1, y1, mu], drawn as mats
    wheel_friction: np.ndarray | None = None  # (K, wheels) the friction under each wheel, or None
    urdf: dict | None = None  # a URDF robot's build record (metrics.json's robot_model.urdf), or None

    @property
    def num_frames(self) -> int:
        return len(self.t)


def font_scale(height: int) -> int:
    """MuJoCo font scale (percent) for a frame height; 100 (18-pixel text) is MuJoCo's smallest."""
    return 100 if height < 720 else 150 if height < 1080 else 200


def frame_times(duration: float, *, fps: float, speed: float) -> np.ndarray:
    """Frame times t_k = k * speed / fps for every k with t_k <= duration (s); (K,)."""
    count = int(math.floor(duration * fps / speed + 1e-6)) + 1  # a record ending 1e-13 s short still ends on a frame
    return np.arange(count) * (speed / fps)


def simplify_path(points: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the vertices kept by Ramer-Douglas-Peucker simplification.

    Args:
      points: (N, 2) polyline (m).
      tol: Largest distance (m) of a dropped vertex from the simplified polyline.

    Returns:
      Sorted indices (M,), always including the first and the last vertex.
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1:b] - points[a]
        length = math.hypot(seg[0], seg[1])
        if length < 1e-12:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        else:
            dist = np.abs(rel[:, 0] * seg[1] - rel[:, 1] * seg[0]) / length
        i = int(np.argmax(dist))
        if dist[i] > tol:
            keep[a + 1 + i] = True
            stack += [(a, a + 1 + i), (a + 1 + i, b)]
    return np.flatnonzero(keep)


def _simplified(points: np.ndarray) -> np.ndarray:
    tol = SIMPLIFY_TOL
    idx = simplify_path(points, tol)
    while len(idx) > MAX_SEGMENTS + 1:
        tol *= 2.0
        idx = simplify_path(points, tol)
    return idx


def _interpolate(t: np.ndarray, samples: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, ...) samples recorded at t (N,) to times (K,)."""
    i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    w = np.clip((times - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
    w = w.reshape((-1,) + (1,) * (samples.ndim - 1))
    return (1.0 - w) * samples[i] + w * samples[i + 1]


def _overhead_view(points: np.ndarray, *, width: int, height: int, fovy: float) -> tuple[np.ndarray, float]:
    """Straight-down free camera that frames all points; returns (view, ribbon width).

    The points (and the robot's half-size around them) fill at most OVERHEAD_FILL of the
    frame's height and width, so the text overlay (top) and legend (bottom) stay off the paths.
    """
    lo, hi = points.min(axis=0) - 0.3, points.max(axis=0) + 0.3
    center, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    tan = math.tan(math.radians(fovy) / 2.0)
    distance = max(half[1] / OVERHEAD_FILL[1], half[0] * height / (width * OVERHEAD_FILL[0])) / tan
    metres_per_pixel = 2.0 * distance * tan / height
    # Azimuth 90, elevation -90: +x to the right, +y up on the screen.
    return np.array([center[0], center[1], distance, 90.0, -90.0]), max(FOLLOW_RIBBON, 4.0 * metres_per_pixel)


def _follow_azimuth(pose_ideal: np.ndarray) -> float:
    """World azimuth (deg) of the follow camera: looking along the plan's overall direction."""
    d = pose_ideal[-1, :2] - pose_ideal[0, :2]
    heading = math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 0.5 else float(pose_ideal[0, 2])
    return math.degrees(heading)


def _side_view(model: mujoco.MjModel, qpos: np.ndarray, *, width: int, height: int) -> np.ndarray:
    """Fixed free camera looking along +y at the x-z plane, framing the robot in every
    configuration of qpos (N, nq); returns [lookat x, lookat z, distance, 90, 0] (m, deg).

    The extent is that of the visible geoms' bounding boxes (MuJoCo's geom_aabb, turned into the
    world) plus SIDE_MARGIN; it fills at most OVERHEAD_FILL of the frame, which keeps the text
    overlay (top) and the legend (bottom) off the robot. The camera stands back by the robot's
    depth too, so the near faces (at y < 0) fit as well.
    """
    data = mujoco.MjData(model)
    shown = np.asarray(mujoco.MjvOption().geomgroup)[np.clip(model.geom_group, 0, 5)] != 0
    center, half = model.geom_aabb[shown, :3], model.geom_aabb[shown, 3:]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_normalizeQuat(model, data.qpos)
        mujoco.mj_kinematics(model, data)
        rot = data.geom_xmat[shown].reshape(-1, 3, 3)
        mid = data.geom_xpos[shown] + np.einsum("gij,gj->gi", rot, center)
        reach = np.einsum("gij,gj->gi", np.abs(rot), half)
        lo, hi = np.minimum(lo, (mid - reach).min(axis=0)), np.maximum(hi, (mid + reach).max(axis=0))
    lo, hi = lo - SIDE_MARGIN, hi + SIDE_MARGIN
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    tan = math.tan(math.radians(float(model.vis.global_.fovy)) / 2.0)
    distance = max(half[2] / OVERHEAD_FILL[1], half[0] * height / (width * OVERHEAD_FILL[0])) / tan - lo[1]
    # Azimuth 90, elevation 0: looking along +y, +x to the right and +z up on the screen.
    return np.array([mid[0], mid[2], distance, 90.0, 0.0])


def _side_plan(result, spec: mujoco.MjSpec, times: np.ndarray, *, width: int, height: int, title: str) -> FramePlan:
    """The :class:`FramePlan` of a run in a scene without a floor (see :func:`plan_frames`)."""
    T, m = result.trajectory, result.metrics
    missing = [k for k in ("q", "theta_predicted", "torso", "torso_ideal") if k not in T]
    if missing:
        raise ValueError(f"a video of {m['robot']} (no floor: a side view) needs the run's recorded "
                         f"{', '.join(missing)}; this result has {', '.join(sorted(T))}")
    t = np.asarray(T["t"], dtype=float)
    qpos = _interpolate(t, np.asarray(T["qpos"], dtype=float), times)
    qpos_ideal = _interpolate(t, np.asarray(T["qpos_ideal"], dtype=float), times)
    # Theta is q's last coordinate, q = (psi, ell, theta).
    angles = _interpolate(t, np.column_stack([np.asarray(T["q"], dtype=float)[:, -1],
                                              np.asarray(T["theta_predicted"], dtype=float)]), times)
    torso = _interpolate(t, np.asarray(T["torso"], dtype=float), times)
    torso_ideal = _interpolate(t, np.asarray(T["torso_ideal"], dtype=float), times)
    view = _side_view(spec.compile(), np.concatenate([qpos, qpos_ideal]), width=width, height=height)
    none = np.zeros((0, 2))
    return FramePlan(
        robot=m["robot"], friction=None, width=width, height=height, camera=SIDE, t=times, qpos=qpos,
        qpos_ideal=qpos_ideal, drift=np.hypot(*(torso - torso_ideal).T), ideal_path=none, reference_path=None,
        trail=none, trail_count=np.zeros(len(times), dtype=int), position=torso, goal=None, ribbon=0.0, view=view,
        title=title, plant=str(m["plant"]), angles=angles)


def plan_frames(result, *, width: int, height: int, fps: float, speed: float, camera: str) -> FramePlan:
    """The frames of a run's video, from its recorded trajectory.

    A scene without a floor (the hopper, in flight in the vertical x-z plane) is seen from the
    side whichever camera is asked: a fixed camera looking along +y, framing the robot over the
    whole run. Its centre of mass does not move (zero momentum), so following it and framing the
    whole run are the same fixed view.

    Args:
      result: A :class:`~nhsim.results.RunResult` (``trajectory`` with t, qpos, qpos_ideal, pose,
        pose_ideal, optional reference; ``metrics`` with robot, friction, params, plant). Without
        a floor, q (psi, ell, theta), theta_predicted, torso and torso_ideal instead of the poses.
      width: Frame width (pixels).
      height: Frame height (pixels).
      fps: Frames per second of the video.
      speed: Simulated seconds per second of video (1 = real time).
      camera: "follow" (tracks the robot) or "overhead" (fixed, frames the whole run).

    Returns:
      A :class:`FramePlan`.

    Raises:
      ValueError: the trajectory lacks what a frame shows.
    """
    T, m = result.trajectory, result.metrics
    spec = scene_spec(scene_of(m), urdf=urdf_of(m))
    # A user's floor may be unnamed: its description says whether the wheels found one.
    floor = (m["robot_model"].get("floor_geom") is not None if "robot_model" in m
             else spec.geom("floor") is not None)
    missing = [k for k in ("t", "qpos", "qpos_ideal") + (("pose", "pose_ideal") if floor else ()) if k not in T]
    if missing:
        raise ValueError(f"a video needs the run's recorded {', '.join(missing)}; this result has "
                         f"{', '.join(sorted(T))}")
    t = np.asarray(T["t"], dtype=float)
    if len(t) < 2:
        raise ValueError(f"a video needs a run of at least two samples, this one has {len(t)}")
    times = t[0] + frame_times(float(t[-1] - t[0]), fps=fps, speed=speed)
    title = f"{m.get('scenario', '')} ({m['plant']})" + (f"  {speed:g}x speed" if speed != 1.0 else "")
    if not floor:
        return _side_plan(result, spec, times, width=width, height=height, title=title)
    pose, pose_ideal = np.asarray(T["pose"], dtype=float), np.asarray(T["pose_ideal"], dtype=float)
    position = _interpolate(t, pose[:, :2], times)
    position_ideal = _interpolate(t, pose_ideal[:, :2], times)

    ideal_path = pose_ideal[_simplified(pose_ideal[:, :2]), :2]
    reference_path = None
    if T.get("reference") is not None:
        reference = np.asarray(T["reference"], dtype=float)
        reference_path = reference[_simplified(reference[:, :2]), :2]
    trail_idx = _simplified(pose[:, :2])
    trail = pose[trail_idx, :2]
    # Vertices recorded at or before each frame time are driven; the tip is drawn to `position`.
    trail_count = np.searchsorted(t[trail_idx], times, side="right")

    goal = m.get("params", {}).get("goal")
    goal = None if goal is None else np.asarray(goal, dtype=float)
    fovy = float(spec.visual.global_.fovy)
    if camera == "overhead":
        points = [ideal_path, trail] + ([reference_path] if reference_path is not None else [])
        if goal is not None:
            points.append(goal[None, :2])
        view, ribbon = _overhead_view(np.concatenate(points), width=width, height=height, fovy=fovy)
    else:
        view = np.array([0.0, 0.0, FOLLOW_DISTANCE, _follow_azimuth(pose_ideal), FOLLOW_ELEVATION])
        ribbon = FOLLOW_RIBBON
    return FramePlan(
        robot=scene_of(m), urdf=urdf_of(m), friction=m["friction"], width=width, height=height, camera=camera,
        t=times,
        qpos=_interpolate(t, np.asarray(T["qpos"], dtype=float), times),
        qpos_ideal=_interpolate(t, np.asarray(T["qpos_ideal"], dtype=float), times),
        drift=np.hypot(*(position - position_ideal).T), ideal_path=ideal_path, reference_path=reference_path,
        trail=trail, trail_count=trail_count, position=position, goal=goal, ribbon=ribbon, view=view,
        title=title, plant=str(m["plant"]), patches=tuple(tuple(p) for p in m.get("floor_patches") or ()),
        wheel_friction=_held(t, T.get("wheel_friction"), times))


def _held(t: np.ndarray, samples: np.ndarray | None, times: np.ndarray) -> np.ndarray | None:
    """(K, ...) the last of the (N, ...) samples at or before each frame time; None for None."""
    if samples is None:
        return None
    return np.asarray(samples)[np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)]


def readout(plan: FramePlan, k: int) -> tuple[str, str]:
    """The top-left overlay's (names, values) at frame k, one line each: time, friction and drift
    on the floor (the friction under the wheels where the floor has patches: one value, or the
    lowest and highest under any wheel); in flight, time and the body angle theta against the
    constraint's prediction."""
    p = plan
    if p.angles is not None:
        theta, predicted = p.angles[k]
        return ("time\ntheta\npredicted\ndifference",
                f"{p.t[k]:.2f} s\n{theta:.4f} rad\n{predicted:.4f} rad\n{theta - predicted:.1e} rad")
    drift = p.drift[k]
    drift_text = f"{1e3 * drift:.1f} mm" if drift < 1.0 else f"{drift:.3f} m"
    under = p.wheel_friction[k] if p.wheel_friction is not None else p.friction
    values = [float(v) for v in np.ravel(np.asarray(under, dtype=object)) if v is not None]
    low, high = min(values), max(values)
    friction = f"{low:.2f}" if low == high else f"{low:.2f} - {high:.2f}"
    return "time\nfriction\ndrift", f"{p.t[k]:.2f} s\n{friction}\n{drift_text}"


def _rgba(key: str, alpha: float = 1.0) -> np.ndarray:
    return np.array([c / LIGHT_GAIN for c in COLORS[key]] + [alpha], dtype=np.float32)


def _ribbon(a: np.ndarray, b: np.ndarray, *, width: float, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(size, pos, mat) of a flat box from a to b (2,) lying on the floor at height z, or None."""
    d = b - a
    length = math.hypot(d[0], d[1])
    if length < 1e-9:
        return None
    c, s = d[0] / length, d[1] / length
    mat = np.array([c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0])
    # End to end, no overlap: overlapping coplanar faces of one colour still flicker in light spots.
    size = np.array([0.5 * length, 0.5 * width, 0.0008])
    pos = np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), z])
    return size, pos, mat


def _polyline(points: np.ndarray, *, width: float, z: float) -> list:
    """(size, pos, mat) of the flat boxes along a polyline (P, 2), skipping zero-length steps."""
    out = []
    for i in range(len(points) - 1):
        geom = _ribbon(points[i], points[i + 1], width=width, z=z)
        if geom is not None:
            out.append(geom)
    return out


def _overhead_visual(spec: mujoco.MjSpec, *, distance: float) -> None:
    """Visual settings (only) for a camera ``distance`` m straight above the floor.

    Clipping planes: the far one beyond the floor, the near one at a tenth of the distance,
    which keeps the depth buffer fine enough (well under a millimetre at the floor) for the paths
    layered 1.5 mm apart not to z-fight. Light: the headlight shines straight down here, with the
    sun, while from the follow camera it meets the floor at sin(32 deg) ~ 0.53 of its strength;
    diffuse 0.3 and ambient 0.25 give the floor about the same light in both views, below white,
    and no specular light means no glare spot where both lights reflect straight back up.
    """
    extent = spec.compile().stat.extent
    spec.visual.map.zfar = max(spec.visual.map.zfar, 4.0 * distance / extent)
    spec.visual.map.znear = 0.1 * distance / extent
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    for light in spec.lights:
        light.specular = [0.0, 0.0, 0.0]


def _side_visual(spec: mujoco.MjSpec, *, view: np.ndarray) -> None:
    """A wall BACKDROP_DEPTH m behind the plane of motion, in BACKDROP_CELL m squares, for the
    side view of a floorless scene (otherwise a black void without a scale). It is a world geom
    of the renderer's own model only, with no contact: the recorded run is never simulated."""
    spec.add_texture(name="nhsim_backdrop", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.86, 0.86, 0.84], rgb2=[0.78, 0.78, 0.76],
                     width=256, height=256)
    # The checker texture holds 2 x 2 squares; on a plane, texuniform repeats it texrepeat times
    # per 2 m (measured: texrepeat 5 drew 0.2 m squares), so 1 / cell gives squares of cell.
    repeat = 1.0 / BACKDROP_CELL
    material = spec.add_material(name="nhsim_backdrop", texrepeat=[repeat, repeat], texuniform=True, reflectance=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "nhsim_backdrop"
    # A plane's normal is its +z: turned 90 deg about x it faces -y, the camera.
    half = math.sqrt(0.5)
    spec.worldbody.add_geom(name="nhsim_backdrop", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20.0, 20.0, 1.0],
                            pos=[float(view[0]), BACKDROP_DEPTH, float(view[1])], quat=[half, half, 0.0, 0.0],
                            material="nhsim_backdrop", contype=0, conaffinity=0)


class FrameRenderer:
    """Draws the frames of a :class:`FramePlan` (one GL context; use in one process or thread).

    Args:
      plan: The frames to draw.

    Raises:
      mujoco.FatalError, RuntimeError: the GL backend cannot start (callers turn this into
        :class:`nhsim.video.RenderError`).
    """

    def __init__(self, plan: FramePlan):
        self.plan = plan
        spec = scene_spec(plan.robot, urdf=plan.urdf, friction=plan.friction)
        if plan.patches and plan.camera != SIDE:  # drawn only: the frames' poses are the run's
            add_mats(spec, tuple(Patch(*p) for p in plan.patches))
        # The offscreen framebuffer must hold the frame; visual settings only, physics untouched.
        spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, plan.width)
        spec.visual.global_.offheight = max(spec.visual.global_.offheight, plan.height)
        # 2x multisampling: edges as smooth to the eye as MuJoCo's default 4x, 20 % less render time.
        spec.visual.quality.offsamples = 2
        if plan.camera == "overhead":
            _overhead_visual(spec, distance=float(plan.view[2]))
        elif plan.camera == SIDE:
            _side_visual(spec, view=plan.view)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.ideal = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=plan.height, width=plan.width,
                                        font_scale=mujoco.mjtFontScale(font_scale(plan.height)))
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self.camera = self._camera()
        try:  # the follow camera looks at the chassis, or at the whole model's centre of mass
            self.follow = self.model.body(FOLLOW_BODY).name
        except KeyError:
            self.follow = "world"
        self.static = self._static_geoms()
        self.pixels = np.empty((plan.height, plan.width, 3), dtype=np.uint8)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _camera(self) -> mujoco.MjvCamera:
        """A free camera; "follow" moves its lookat to the chassis' centre of mass every frame.

        (MuJoCo's mjCAMERA_TRACKING does the same, but moves lookat from where the previous frame
        left it, so a frame's last bits would depend on which frames its worker drew before.)
        """
        cam = mujoco.MjvCamera()
        x, y, distance, azimuth, elevation = (float(v) for v in self.plan.view)
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = [x, 0.0, y] if self.plan.camera == SIDE else [x, y, 0.0]
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
        return cam

    def _static_geoms(self) -> list:
        """(type, size, pos, mat, rgba) of everything drawn the same in every frame."""
        p, w = self.plan, self.plan.ribbon
        out = []
        if p.reference_path is not None:  # wider than, and under, the ideal path: a dark rim where they agree
            out += [("ref", g) for g in _polyline(p.reference_path, width=2.0 * w, z=0.0010)]
        out += [("ideal", g) for g in _polyline(p.ideal_path, width=w, z=0.0025)]
        geoms = []
        for kind, (size, pos, mat) in out:
            rgba = _rgba("reference" if kind == "ref" else "ideal")
            geoms.append((mujoco.mjtGeom.mjGEOM_BOX, size, pos, mat, rgba))
        if p.goal is not None:
            gx, gy, gth = p.goal
            # mjv_initGeom takes the model's size convention: cylinder (radius, half-height).
            geoms.append((mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.28, 0.0008, 0.0]),
                          np.array([gx, gy, 0.0002]), np.eye(3).ravel(), _rgba("goal")))
            tip = np.array([gx + 0.32 * math.cos(gth), gy + 0.32 * math.sin(gth)])
            size, pos, mat = _ribbon(np.array([gx, gy]), tip, width=0.045, z=0.006)
            geoms.append((mujoco.mjtGeom.mjGEOM_BOX, size, pos, mat, _rgba("goal")))
        return geoms

    def _add(self, scene: mujoco.MjvScene, kind, size, pos, mat, rgba) -> None:
        if scene.ngeom >= scene.maxgeom:
            return  # MuJoCo's own behaviour when the scene is full: the rest is not drawn
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, kind, size, pos, mat, np.asarray(rgba, dtype=np.float32))
        g.specular = 0.0
        g.castshadow = 0
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1

    def _add_ghost(self, scene: mujoco.MjvScene, k: int) -> None:
        """The robot at the ideal plant's configuration: wire boxes around its geoms, and a
        translucent footprint on the floor (its bodies' shadow from straight above) if there is one."""
        self.ideal.qpos[:] = self.plan.qpos_ideal[k]
        mujoco.mj_normalizeQuat(self.model, self.ideal.qpos)
        mujoco.mj_kinematics(self.model, self.ideal)
        first = scene.ngeom
        mujoco.mjv_addGeoms(self.model, self.ideal, self.option, self.perturb, mujoco.mjtCatBit.mjCAT_DYNAMIC.value,
                            scene)
        added = [(g.type, g.size.copy(), g.pos.copy(), g.mat.copy()) for g in scene.geoms[first:scene.ngeom]]
        scene.ngeom = first
        for _, size, pos, mat in added:
            if size.max() < GHOST_MIN_SIZE:
                continue
            self._add(scene, mujoco.mjtGeom.mjGEOM_LINEBOX, size * GHOST_SCALE, pos, mat.ravel(), _rgba("ghost"))
            footprint = np.array([size[0], size[1], 0.0008]) if mat[2, 2] > 0.99 and self.plan.camera != SIDE else None
            if footprint is not None and size[2] > 0.5 * size[:2].min():  # flat-lying bodies only (the chassis)
                self._add(scene, mujoco.mjtGeom.mjGEOM_BOX, footprint, np.array([pos[0], pos[1], 0.0015]),
                          mat.ravel(), _rgba("ghost", GHOST_ALPHA))

    def _decorate(self, k: int) -> None:
        scene, p, w = self.renderer.scene, self.plan, self.plan.ribbon
        if p.camera == SIDE:  # no floor: no paths, no trail, no goal; the ideal robot only
            self._add_ghost(scene, k)
            return
        for geom in self.static:
            self._add(scene, *geom)
        count = int(p.trail_count[k])
        trail = np.concatenate([p.trail[:count], p.position[k][None]])
        for size, pos, mat in _polyline(trail, width=0.5 * w, z=0.0040):
            self._add(scene, mujoco.mjtGeom.mjGEOM_BOX, size, pos, mat, _rgba("driven"))
        self._add_ghost(scene, k)

    def _overlay(self, k: int, rect: mujoco.MjrRect, con: mujoco.MjrContext) -> None:
        p = self.plan
        mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, rect, *readout(p, k), con)
        if rect.width >= TITLE_MIN_WIDTH:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPRIGHT, rect, p.title, "", con)
        self._legend(rect, con)

    def _legend_entries(self, *, short: bool) -> list[tuple[str, str]]:
        p = self.plan
        if p.camera == SIDE:
            return [("ghost", "ideal robot" if short else "ideal robot now (zero momentum)")]
        entries = [("ideal", "ideal plan" if short else "ideal plan (no slip)"),
                   ("ghost", "ideal robot" if short else "ideal robot now")]
        if p.reference_path is not None:
            entries.append(("reference", "reference"))
        entries.append(("driven", "driven" if short else f"driven ({p.plant})"))
        if p.goal is not None:
            entries.append(("goal", "goal"))
        return entries

    def _legend(self, rect: mujoco.MjrRect, con: mujoco.MjrContext) -> None:
        """Legend along the bottom edge, wrapped into rows: a colour swatch and a label per entry,
        drawn with MuJoCo's 2D calls (mjr_rectangle, mjr_label)."""
        line, char = int(con.charHeight) + 2, np.asarray(con.charWidth)
        swatch, gap = line, line // 2
        def measure(short: bool) -> list:
            return [(key, label, swatch + 4 + int(sum(char[ord(c)] for c in label)))
                    for key, label in self._legend_entries(short=short)]

        items = measure(False)
        if gap + sum(w + gap for _, _, w in items) > rect.width:  # short labels where one row cannot hold the long
            items = measure(True)
        rows, row, used = [], [], gap
        for item in items:
            if row and used + item[2] + gap > rect.width:
                rows.append(row)
                row, used = [], gap
            row.append(item)
            used += item[2] + gap
        rows.append(row)
        for r, row in enumerate(reversed(rows)):
            y = rect.bottom + r * line
            width = gap + sum(w + gap for _, _, w in row)
            mujoco.mjr_rectangle(mujoco.MjrRect(rect.left, y, width, line), 0.0, 0.0, 0.0, 0.5)
            x = rect.left + gap
            for key, label, w in row:
                red, green, blue = COLORS[key]
                mujoco.mjr_rectangle(mujoco.MjrRect(x, y + line // 3, swatch, max(2, line // 3)), red, green, blue, 1.0)
                mujoco.mjr_label(mujoco.MjrRect(x + swatch + 4, y, w - swatch - 4, line), mujoco.mjtFont.mjFONT_NORMAL,
                                 label, 0, 0, 0, 0, 0.95, 0.95, 0.95, con)
                x += w + gap

    def render(self, k: int) -> np.ndarray:
        """Frame k as a new (height, width, 3) uint8 array."""
        p = self.plan
        self.data.qpos[:] = p.qpos[k]
        mujoco.mj_normalizeQuat(self.model, self.data.qpos)
        mujoco.mj_forward(self.model, self.data)
        if p.camera == "follow":
            self.camera.lookat[:] = self.data.body(self.follow).subtree_com
        ren = self.renderer
        # Twice: mjv_updateScene reads parts of the scene's camera as the previous frame left it,
        # so after one call a frame's last bits (a few pixels, one level) depended on the frame its
        # worker drew before; after two, on this frame alone (0.04 ms a call).
        ren.update_scene(self.data, camera=self.camera, scene_option=self.option)
        ren.update_scene(self.data, camera=self.camera, scene_option=self.option)
        # No shadows: the shadow pass doubles the render time on a software rasterizer.
        ren.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._decorate(k)
        # mujoco.Renderer.render() reads the pixels right after mjr_render; MuJoCo's text overlay
        # has to be drawn in between, in the Renderer's own GL and MjrContext (its private
        # _gl_context and _mjr_context; the Renderer exposes no public hook for this).
        rect = mujoco.MjrRect(0, 0, p.width, p.height)
        con = ren._mjr_context
        if ren._gl_context is not None:
            ren._gl_context.make_current()
        mujoco.mjr_render(rect, ren.scene, con)
        self._overlay(k, rect, con)
        mujoco.mjr_readPixels(self.pixels, None, rect, con)
        return self.pixels[::-1].copy()  # OpenGL's rows run bottom-up
