"""The check every model gets: stepped under seeded random controls within each actuator's
ctrlrange, it raises no MuJoCo warning and its state stays finite."""

import mujoco
import numpy as np


def assert_steps_clean(model: mujoco.MjModel, *, steps: int, every: int, seed: int) -> None:
    """``steps`` physics steps, a new uniform random ctrl every ``every`` steps (seeded)."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    low, high = model.actuator_ctrlrange.T
    for k in range(steps):
        if k % every == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    assert data.warning.number.sum() == 0, [mujoco.mjtWarning(i).name for i, n in enumerate(data.warning.number) if n]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
