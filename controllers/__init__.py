"""Controllers for nhsim: kinematic planners (state -> u_d) and torque layers (u_d -> tau).

All of them take arrays with a leading batch dimension B; one simulation is B = 1.
"""

from controllers.base import OpenLoopPlanner, Planner, TorqueController
from controllers.flatness import DDRFlatness
from controllers.joint_pid import JointRatePID
from controllers.linearizing import FeedbackLinearizing, GtBLinearizing
from controllers.chained import ChainedPlanner, ChainInputs, OpenLoopChained, integrate_chain
from controllers.dynamic_fl import DynamicFeedbackLinearization
from controllers.flat_chain import FlatChain
from controllers.io_lin import PointAheadTracker
from controllers.polar import PolarRegulator
from controllers.reference_pd import ReferencePD
from controllers.references import Circle, FigureEight, Reference, RestToRestLine, make_reference
from controllers.sinusoids import ChainSinusoids, SinusoidStage, SinusoidSteering, steer_chain
from controllers.sliding import SlidingMode, SmoothSlidingMode
from controllers.switching import SwitchingRegulator
from controllers.timing import TimeScaled

__all__ = ["Planner", "OpenLoopPlanner", "TorqueController", "ReferencePD",
           "DDRFlatness", "FeedbackLinearizing", "GtBLinearizing", "JointRatePID",
           "ChainedPlanner", "ChainInputs", "OpenLoopChained", "integrate_chain", "DynamicFeedbackLinearization",
           "FlatChain", "PointAheadTracker", "PolarRegulator", "Reference", "Circle", "FigureEight",
           "RestToRestLine", "make_reference", "ChainSinusoids", "SinusoidStage", "SinusoidSteering", "steer_chain",
           "SlidingMode", "SmoothSlidingMode", "SwitchingRegulator", "TimeScaled"]
