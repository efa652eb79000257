"""Planners the tests share: a constant command and a constant commanded acceleration."""

import numpy as np

from controllers import Planner


class Constant(Planner):
    """u_d = (v, omega), held."""

    def __init__(self, v, omega):
        self.u = np.array([v, omega], dtype=float)

    def command(self, t, pose, internal):
        return np.tile(self.u, (len(pose), 1))


class Ramp(Planner):
    """u_d = (a_v t, a_w t): a constant commanded acceleration."""

    def __init__(self, a_v, a_w):
        self.a = np.array([a_v, a_w])

    def command(self, t, pose, internal):
        return np.tile(self.a * t, (len(pose), 1))
