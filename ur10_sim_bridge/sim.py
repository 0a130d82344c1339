"""The simulated arm behind a joint-velocity interface, with ground-truth clearance and contacts.

``UR10Sim`` (a UR10 unless given another ``RobotDescription``) mimics the UR driver's forward
velocity controller (``/forward_velocity_controller/commands``): one velocity per joint in the
description's joint order, held until the next (``ur10_sim_bridge.held_command``).

Two modes:

* ``servo``: MuJoCo dynamics (2 ms steps, gravity on). A model-based velocity servo
  (``ur10_sim_bridge.physics_step``) makes every joint follow its command as a first-order lag
  of SERVO_TIME_CONSTANT (8 ms: settled to 2 % in < 30 ms) as long as no torque saturates; the
  robot collides with the floor and its pedestal.
* ``kinematic``: exact integration q(t + dt) = q(t) + u dt and qdot = u; no dynamics, no contact
  forces, for fast tests.

Contacts: ``contact_pairs`` names every robot contact (with the environment, an obstacle or
another of its own links) found at any physics step of the last ``step`` call, checked on a
second, detect-only model (``ur10_sim_bridge.model.build_detector_model``) at the steps where
the pairs' distance bounds do not prove the robot clear (``ur10_sim_bridge.contact_monitor``).

Joint position limits are enforced in both modes: the arm stops at a limit, it does not pass it.
All positions (tool0, obstacles) are in the arm's base frame (base_link); base_link sits on a
pedestal ``PEDESTAL_HEIGHT`` above the floor, so z < 0 in base_link is free space.
"""

import copy
import functools
from typing import List, Optional, Sequence, Tuple, Union

from hqp_controller.arm_spec import robot_bodies
from hqp_controller.environment import Environment
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import (DEFAULT_ACCELERATION_LIMIT, DEFAULT_ROBOT, load,
                                              RobotDescription)
import mujoco
import numpy as np
from ur10_sim_bridge.contact_monitor import ContactMonitor
from ur10_sim_bridge.contacts import Contact, CONTACT_KINDS
from ur10_sim_bridge.held_command import HeldCommand, joint_vector, physics_steps
from ur10_sim_bridge.kernels import LIMIT_APPROACH_TIME, SERVO_TIME_CONSTANT
from ur10_sim_bridge.model import (build_model, environment_of, ModelIndex, PEDESTAL_HEIGHT,
                                   TIMESTEP)
from ur10_sim_bridge.obstacle_slots import checked_obstacles, ObstacleSlots
from ur10_sim_bridge.physics_step import kinematic_step, ServoStep

__all__ = ['CONTACT_KINDS', 'Contact', 'DEFAULT_TIMEOUT_DECELERATION', 'LIMIT_APPROACH_TIME',
           'SERVO_TIME_CONSTANT', 'TIMESTEP', 'UR10Sim']

#: Default deceleration after a command timeout, rad/s^2: the arms' default acceleration limit.
DEFAULT_TIMEOUT_DECELERATION = DEFAULT_ACCELERATION_LIMIT

_BASE_IN_WORLD = np.array([0.0, 0.0, PEDESTAL_HEIGHT])
_MODES = ('servo', 'kinematic')


@functools.lru_cache(maxsize=None)
def _compiled_model(description: RobotDescription, environment: Environment) -> mujoco.MjModel:
    """Compile the model once per process, arm and world; every simulation works on a copy."""
    return build_model(description, environment)


class UR10Sim:
    """An arm (the UR10 by default) on a pedestal in MuJoCo, commanded in joint velocities.

    Args:
        mode: ``'servo'`` (dynamics with velocity servos) or ``'kinematic'`` (exact integration).
        q0: (n,) initial joint positions, rad, the description's order; zeros (clipped into
            the limits) if None.
        command_timeout: s without a new command after which the held command ramps to zero;
            None (the default, like the real UR driver) holds the last command forever.
        timeout_deceleration: rate of that ramp, rad/s^2.
        robot: the arm, or a name or URDF path for ``robot_description.load``; default the UR10.
        environment: the static shapes (``ur10_sim_bridge.model.environment_of``); default the
            source tree's ``config/environment.yaml``.
        bounded_contacts: skip the full contact checks at the physics steps where the pairs'
            distance bounds prove the robot clear; False runs them at every step (the same
            reports, slower: the reference the bounds are tested against).

    Raises:
        ValueError: unknown mode, q0 malformed or outside the joint limits, non-positive timeout
            or deceleration.
    """

    def __init__(self, mode: str = 'servo', q0: Optional[Sequence[float]] = None,
                 command_timeout: Optional[float] = None,
                 timeout_deceleration: float = DEFAULT_TIMEOUT_DECELERATION,
                 robot: Union[RobotDescription, str, None] = None,
                 environment: Optional[Environment] = None,
                 bounded_contacts: bool = True) -> None:
        if mode not in _MODES:
            raise ValueError(f'mode must be one of {_MODES}, got {mode!r}')
        self._mode = mode
        self._description = robot if isinstance(robot, RobotDescription) else load(
            robot or DEFAULT_ROBOT)
        self._joint_names = self._description.joint_names
        self._command = HeldCommand(self._joint_names, command_timeout, timeout_deceleration)
        self._bodies = robot_bodies(self._description)
        self._environment = environment_of(environment)
        self._model = copy.deepcopy(_compiled_model(self._description, self._environment))
        self._data = mujoco.MjData(self._model)
        self._index = ModelIndex.of(self._model, self._description)
        self._servo_step = ServoStep(self._model, self._data, self._index)
        self._clearance: Optional[float] = None
        self._monitor = ContactMonitor(self._description, self._environment, self._index,
                                       self._bodies, (self._model, self._data),
                                       bounded_contacts)
        detector = self._monitor.detector
        self._slots = ObstacleSlots(self._index, (self._model, self._data),
                                    (detector.model, detector.data))
        self._viewer = None
        self.reset(q0)

    @property
    def mode(self) -> str:
        """``'servo'`` or ``'kinematic'``."""
        return self._mode

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """Joint names in the description's order (the UR driver's), of commands and states."""
        return self._joint_names

    @property
    def description(self) -> RobotDescription:
        """The simulated arm."""
        return self._description

    @property
    def timestep(self) -> float:
        """Physics timestep, s; ``step`` takes multiples of it."""
        return TIMESTEP

    @property
    def q_min(self) -> np.ndarray:
        """(n,) lower joint limits, rad."""
        return self._index.q_min.copy()

    @property
    def q_max(self) -> np.ndarray:
        """(n,) upper joint limits, rad."""
        return self._index.q_max.copy()

    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model of this simulation (its own copy), e.g. for a viewer."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data of this simulation."""
        return self._data

    def reset(self, q: Optional[Sequence[float]] = None) -> None:
        """Restart at time 0 at rest at ``q``, with a zero command; obstacles are kept.

        Args:
            q: (n,) joint positions, rad; zeros (clipped into the limits) if None.

        Raises:
            ValueError: ``q`` malformed or outside the joint limits.
        """
        if q is None:
            # Zeros where the limits allow (the Panda's fourth joint cannot be straight).
            q = np.clip(np.zeros(len(self._joint_names)), self._index.q_min, self._index.q_max)
        else:
            q = joint_vector(q, 'q', self._joint_names)
        if np.any(q < self._index.q_min) or np.any(q > self._index.q_max):
            raise ValueError(f'q {q} outside the joint limits [{self._index.q_min}, '
                             f'{self._index.q_max}]')
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[:] = q
        self._command.reset()
        self._slots.restart(0.0)
        self._refresh()

    def set_command(self, qdot: Sequence[float]) -> None:
        """Command joint velocities, held until the next command (or the command timeout).

        The arm is not stopped on a stale command unless ``command_timeout`` was given, like the
        real UR forward velocity controller; no velocity clamping is applied either.

        Args:
            qdot: (n,) joint velocities, rad/s, in the description's joint order.

        Raises:
            ValueError: wrong length or a non-finite entry; the previous command stays in force.
        """
        self._command.hold(qdot, self._data.time)

    @property
    def command(self) -> np.ndarray:
        """(n,) command in force, rad/s, after any timeout ramp."""
        return self._command.value.copy()

    def step(self, dt: float = TIMESTEP) -> None:
        """Advance the simulation by ``dt``.

        Args:
            dt: duration, s, a positive multiple of ``timestep`` (2 ms).

        Raises:
            ValueError: ``dt`` is not a positive multiple of the timestep.
        """
        steps = physics_steps(dt)
        data, monitor, slots, command = self._data, self._monitor, self._slots, self._command
        monitor.restart()
        # Obstacle contacts are counted at every physics step; in kinematic mode that needs
        # the positions of every step, which are otherwise computed once at the end.
        watch = bool(slots.obstacles)
        servo = self._mode == 'servo'
        for _ in range(steps):
            if command.timeout is not None:
                command.ramp(data.time)
            if servo:
                self._servo_step(command.value, slots)
                monitor.observe(slots.moving, slots.obstacles, True, watch)
            else:
                kinematic_step(data, self._index, command.value)
                if watch:
                    self._move_obstacles()
                    mujoco.mj_kinematics(self._model, data)
                    monitor.observe(slots.moving, slots.obstacles, False, True)
        if not servo:
            if not watch:
                mujoco.mj_kinematics(self._model, data)
            mujoco.mj_collision(self._model, data)
            monitor.observe(slots.moving, slots.obstacles, True, False)
        self._clearance = None
        if self._viewer is not None and self._viewer.is_running():
            self._viewer.sync()

    def state(self) -> Tuple[float, np.ndarray, np.ndarray]:
        """Return the current state.

        Returns:
            (t, q, qdot): time, s; (n,) joint positions, rad; (n,) joint velocities, rad/s; in
            the UR driver's joint order.
        """
        return float(self._data.time), self._data.qpos.copy(), self._data.qvel.copy()

    def tool0_pose(self) -> Tuple[np.ndarray, np.ndarray]:
        """Return the pose of the ``tool0`` frame in base_link.

        Returns:
            (position (3,) m, rotation (3, 3)) of tool0 in base_link.
        """
        site = self._index.tool0_site
        return (self._data.site_xpos[site] - _BASE_IN_WORLD,
                self._data.site_xmat[site].reshape(3, 3).copy())

    def set_obstacles(self, obstacles: Sequence[Ellipsoid]) -> None:
        """Replace the obstacles; each moves at its own constant velocity from now on.

        Obstacles exert no force on the robot; they only count for ``clearance`` and
        ``contacts``.

        Args:
            obstacles: ellipsoids in base_link, at most ``OBSTACLE_SLOTS`` of them.

        Raises:
            ValueError: more obstacles than slots, or an entry that is not an Ellipsoid; the
                previous obstacles are kept.
        """
        obstacles = checked_obstacles(obstacles)
        self._monitor.set_obstacles(len(obstacles))
        self._slots.fill(obstacles, float(self._data.time))
        self._refresh()

    def obstacles(self) -> List[Ellipsoid]:
        """Return the obstacles with their centres at the current time, in base_link."""
        return self._slots.at(float(self._data.time))

    def clearance(self) -> float:
        """Return the ground-truth clearance between the robot and the obstacles.

        The minimum over every robot collision geom (mesh convex hulls, base included) and every
        obstacle of ``mj_geomDistance``; negative when they penetrate. Evaluated at the current
        state, i.e. after the last physics step of the last ``step`` call, once per state and
        only when asked: at the rate it is published, not at every physics step; the pairs'
        distance bounds (``ur10_sim_bridge.pair_bounds``) spare the pairs that cannot be the
        nearest.

        Returns:
            Signed distance, m; ``inf`` without obstacles.
        """
        if self._clearance is None:
            self._clearance = self._monitor.clearance()
        return self._clearance

    def contacts(self) -> int:
        """Return the number of (robot geom, obstacle) pairs in contact at the current state.

        Obstacles exert no force: a contact is a safety violation, not a physical event. The
        check runs at every physics step (see ``contact_steps``).

        Returns:
            Number of pairs with signed distance <= 0.
        """
        return self._monitor.contacts

    @property
    def contact_steps(self) -> int:
        """Physics steps since the last reset or obstacle change that ended with a contact.

        Counted at every 2 ms step, so that a contact between two reads of ``contacts`` (a
        publisher's rate) is not missed.
        """
        return self._monitor.contact_steps

    def environment_contacts(self) -> int:
        """Return the number of contacts of the robot with the floor or its pedestal.

        In servo mode these are physical contacts that push back; in kinematic mode the robot
        passes through, and this reports where it would have touched.

        Returns:
            Number of contacts at the current state.
        """
        if self._mode == 'kinematic':
            mujoco.mj_collision(self._model, self._data)
        return int(self._data.ncon)

    def contact_pairs(self) -> List[Contact]:
        """Return every robot contact of the last ``step`` call, one per pair of bodies.

        Checked at each physics step of that call in servo mode, at its end in kinematic mode
        (after a ``reset`` or ``set_obstacles``, at the current state): contacts with the
        environment (``config/environment.yaml``), with the obstacles and between non-adjacent
        links of the robot, on the convex hulls of the collision meshes. Obstacles and self
        contacts exert no force; in kinematic mode nothing does.

        Returns:
            The contacts, sorted.
        """
        return self._monitor.contact_pairs()

    def robot_description(self, resolve_packages: bool = False) -> str:
        """Return the URDF, for ``/robot_description``.

        Args:
            resolve_packages: mesh URIs as ``file://`` paths instead of ``package://``.

        Returns:
            The URDF XML text.
        """
        return self._description.urdf_text(resolve_packages)

    @property
    def viewer(self) -> object:
        """The passive viewer ``launch_viewer`` opened, or None."""
        return self._viewer

    def launch_viewer(self) -> object:
        """Open MuJoCo's passive viewer on this simulation; ``step`` then keeps it in sync.

        Needs a display; nothing else in this class does.

        Returns:
            The viewer handle (``mujoco.viewer.Handle``).
        """
        import mujoco.viewer
        self._viewer = mujoco.viewer.launch_passive(self._model, self._data)
        return self._viewer

    def close(self) -> None:
        """Close the viewer, if one is open."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def _refresh(self) -> None:
        """Recompute everything derived from the state after a reset or new obstacles."""
        self._move_obstacles()
        monitor, slots = self._monitor, self._slots
        monitor.detector.mark_stale()
        if self._mode == 'servo':
            mujoco.mj_step1(self._model, self._data)
        else:
            mujoco.mj_kinematics(self._model, self._data)
            mujoco.mj_collision(self._model, self._data)
        self._clearance = None
        monitor.restart()
        monitor.observe(slots.moving, slots.obstacles, True, True)
        monitor.contact_steps = 0

    def _move_obstacles(self) -> None:
        """Put the mocap bodies of the obstacles where they are at the current time."""
        self._slots.place(self._data.time)
