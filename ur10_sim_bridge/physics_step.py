"""One physics step of the simulated arm: the velocity servo on MuJoCo's dynamics, or exact.

* :class:`ServoStep`: a model-based velocity servo, tau = M(q) (u - qdot) / SERVO_TIME_CONSTANT
  + bias(q, qdot) (gravity, Coriolis), clipped to the URDF efforts (the actuators' ctrlrange):
  without saturation or contact each joint follows u as a first-order lag of time constant
  SERVO_TIME_CONSTANT, decoupled from the others and from the configuration. Near a limit, u is
  reduced so that the joint brakes onto it.
* :func:`kinematic_step`: q(t + dt) = q(t) + u dt, stopping at the joint limits.
"""

from hqp_controller.jit import entry_point
import mujoco
import numpy as np
from ur10_sim_bridge.kernels import add_to, LIMIT_GAIN, servo_velocity
from ur10_sim_bridge.model import ModelIndex, TIMESTEP
from ur10_sim_bridge.obstacle_slots import ObstacleSlots

# The kernels' machine code, without numba's type dispatch: their arguments are the
# C-contiguous float64 (n,) views and arrays of the simulation.
_SERVO_VELOCITY = entry_point(servo_velocity)
_ADD_TO = entry_point(add_to)


class ServoStep:
    """The servo's physics step on a model and its data.

    Args:
        model: the physics model.
        data: its data.
        index: the model's ids (joint limits).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex) -> None:
        self._model, self._data = model, data
        # Views into the MjData buffers, which live as long as the MjData.
        self._qpos, self._qvel = data.qpos, data.qvel
        self._ctrl, self._bias = data.ctrl, data.qfrc_bias
        self._velocity = np.zeros(model.nv)
        self._lower = index.q_min * LIMIT_GAIN
        self._upper = index.q_max * LIMIT_GAIN

    def __call__(self, command: np.ndarray, slots: ObstacleSlots) -> None:
        """Advance one physics step under ``command`` (n,) rad/s, moving ``slots``' obstacles.

        Expects ``mj_step1`` to be current, and leaves it current for the new state.
        """
        model, data, velocity = self._model, self._data, self._velocity
        # One compiled call on cached views of MjData: numpy call overhead dominates here.
        _SERVO_VELOCITY(self._qpos, self._qvel, command, self._lower, self._upper, velocity)
        mujoco.mj_mulM(model, data, self._ctrl, velocity)
        # MuJoCo clips ctrl to the actuators' ctrlrange, the URDF efforts.
        _ADD_TO(self._ctrl, self._bias)
        mujoco.mj_step2(model, data)
        if slots.moving:
            slots.place(data.time)
        mujoco.mj_step1(model, data)


def kinematic_step(data: mujoco.MjData, index: ModelIndex, command: np.ndarray) -> None:
    """Integrate ``command`` (n,) rad/s exactly over one physics step, stopping at the limits."""
    q = data.qpos.copy()
    data.qpos[:] = np.minimum(np.maximum(q + command * TIMESTEP, index.q_min), index.q_max)
    data.qvel[:] = (data.qpos - q) / TIMESTEP
    data.time += TIMESTEP
