"""Model elements by id: their labels for messages, and the MjSpec elements that compile to them.

nhsim finds a model's elements by id on the compiled model, never by name: most of MuJoCo's sample
models, and every model compiled from URDF, leave their geoms, bodies, free joints and actuators
unnamed. A name appears only where a person reads it (messages, metrics.json's descriptive
fields), through :func:`label`: the element's name, or ``<kind> #<id>`` where it has none, the
numbering of the compiled model (as ``nhsim doctor`` prints it).

A model edit through MjSpec (:mod:`nhsim.edits`) needs the spec element of an id: the spec is
compiled and each element read back at the id it compiled to (:func:`spec_elements`), so an
unnamed element needs no name. The one place a spec must refer to an element by name is a
contact ``<pair>``: :func:`ensure_name` then gives an unnamed geom a name in nhsim's own working
copy of the spec (see :func:`nhsim.floors.apply_floor`).
"""

from __future__ import annotations

from typing import Any

import mujoco

__all__ = ["KINDS", "label", "labels", "spec_elements", "ensure_name"]

# The element kinds nhsim's roles and edits touch: mjtObj -> the kind's word in a label.
KINDS = {mujoco.mjtObj.mjOBJ_BODY: "body", mujoco.mjtObj.mjOBJ_JOINT: "joint", mujoco.mjtObj.mjOBJ_GEOM: "geom",
         mujoco.mjtObj.mjOBJ_ACTUATOR: "actuator", mujoco.mjtObj.mjOBJ_TENDON: "tendon"}
# The MjSpec list of each kind's elements.
_SPEC_LISTS = {mujoco.mjtObj.mjOBJ_BODY: "bodies", mujoco.mjtObj.mjOBJ_JOINT: "joints",
               mujoco.mjtObj.mjOBJ_GEOM: "geoms", mujoco.mjtObj.mjOBJ_ACTUATOR: "actuators",
               mujoco.mjtObj.mjOBJ_TENDON: "tendons"}


def label(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    """How a message names element ``i`` of kind ``obj``: its name, or ``'<kind> #<i>'`` without one.

    Args:
      model: The compiled model.
      obj: The element's kind (``mujoco.mjtObj.mjOBJ_GEOM``, ...).
      i: Its id in ``model``.
    """
    kind = KINDS.get(obj) or obj.name.removeprefix("mjOBJ_").lower()
    return mujoco.mj_id2name(model, obj, int(i)) or f"{kind} #{int(i)}"


def labels(model: mujoco.MjModel, obj: mujoco.mjtObj, ids) -> tuple[str, ...]:
    """:func:`label` of each of ``ids``."""
    return tuple(label(model, obj, i) for i in ids)


def spec_elements(spec: mujoco.MjSpec, obj: mujoco.mjtObj) -> tuple[mujoco.MjModel, dict[int, Any]]:
    """The spec's elements of one kind by the id each compiles to.

    Compiles the spec as it stands (MuJoCo then records each element's id on it).

    Args:
      spec: The spec; it is not modified.
      obj: A kind of :data:`KINDS`.

    Returns:
      (the compiled model, {id: spec element}).
    """
    model = spec.compile()
    return model, {int(e.id): e for e in getattr(spec, _SPEC_LISTS[obj])}


def ensure_name(spec: mujoco.MjSpec, element: Any, *, stem: str) -> str:
    """The element's name, after giving it one if it had none: ``stem``, or ``stem_2``, ``stem_3``
    ... whichever no element of the spec has. Only for nhsim's own working copy of a spec, where
    MuJoCo needs a name (a ``<pair>``'s geoms) and no label a person reads comes from it."""
    if element.name:
        return element.name
    taken = {e.name for kind in _SPEC_LISTS.values() for e in getattr(spec, kind)}
    name, k = stem, 1
    while name in taken:
        k += 1
        name = f"{stem}_{k}"
    element.name = name
    return name
