"""The hopper-in-flight scenario (Example 14.8): reorient the body with periodic leg motions.

``hopper-reorient`` runs N loops of an ellipse in the shape plane (psi, ell) (:class:`controllers.
hopper_gait.ShapeLoop`), with the swing chosen so that the zero-momentum constraint turns the body
by ``rotation``; it reports the net rotation on physics against the ideal plant, the loop integral
and the constraint along the path taken, and the momentum residual (:func:`nhsim.robots.hopper.hopper_metrics`).
The book gives no numbers for this example; the defaults are a 10 kg body with a 1 kg foot.
"""

from __future__ import annotations

import math

from nhsim.params import Param
from nhsim.scenario import Scenario

__all__ = ["HOPPER_SCENARIOS"]


def _gait(values):
    """The gait, sized on the run's model (``values["hopper"]``, from the hopper's description), else
    on the shipped one."""
    from nhsim.robots.hopper import gait_from, hopper_params

    if "hopper" in values:
        return gait_from(values, values["hopper"])
    from nhsim.models import load_model

    return gait_from(values, hopper_params(load_model("hopper")))


def _reorient() -> Scenario:
    return Scenario(
        name="hopper-reorient",
        stack=(),  # the params list the whole torque stack
        robot="hopper",
        example="Example 14.8",
        summary="hopper in flight: leg loops in (psi, ell) turn the body at zero angular momentum",
        params=(
            Param("start", (0.0, 0.0, 0.0), "rad,m,rad", "start psi,ell,theta (the loop's base shape and "
                  "the body angle)", kind="pose"),
            Param("rotation", math.pi / 4, "rad", "body rotation to achieve (sign: direction)"),
            Param("cycles", 4, "", "number of leg loops N", kind="int", minimum=1, strict=False),
            Param("T", 2.0, "s", "time of one loop", minimum=0.0),
            Param("a_ell", 0.25, "m", "leg stroke: ell runs from ell0 to ell0 + a_ell", minimum=0.0),
            Param("timing", "smooth", "", "phase of the loops: quintic rest to rest, or linear (starts at speed)",
                  kind="choice", choices=("smooth", "linear")),
            Param("settle", 0.5, "s", "time simulated after the last loop", minimum=0.0, strict=False),
            Param("inner", "fl", "", "torque layer: G^T B linearization or PD", kind="choice", choices=("fl", "pd")),
            Param("wn", 20.0, "rad/s", "linearizing layer: natural frequency of the shape error", minimum=0.0),
            Param("zeta", 1.0, "", "linearizing layer: damping ratio", minimum=0.0),
            Param("kp_psi", 150.0, "N m/rad", "PD layer: hip stiffness", minimum=0.0, strict=False),
            Param("kd_psi", 15.0, "N m s/rad", "PD layer: hip damping", minimum=0.0, strict=False),
            Param("kp_ell", 2000.0, "N/m", "PD layer: leg stiffness", minimum=0.0, strict=False),
            Param("kd_ell", 100.0, "N s/m", "PD layer: leg damping", minimum=0.0, strict=False),
            Param("planner_rate", 100.0, "Hz", "record rate (the torque layer reads the gait every physics step)",
                  minimum=0.0),
        ),
        planner=_gait,
        duration=lambda v: v["cycles"] * v["T"] + v["settle"],
        goal=lambda v: None,
    )


HOPPER_SCENARIOS: tuple[Scenario, ...] = (_reorient(),)
