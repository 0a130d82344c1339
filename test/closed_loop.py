"""In-process closed loop for obstacle tests: Controller + UR10Sim, markers through the tracker.

No ROS graph: the obstacles reach the controller the way ``/obstacles`` does, as stamped
MarkerArray messages sampled at ``marker_rate``, held, delayed by ``latency`` and read by a
real ``hqp_dmp_ros.obstacle_tracker.ObstacleTracker``; the simulation is given the true obstacles
every tick and moves them at their velocities, and its clearance and contacts are read every
physics step: ground truth.
"""

from dataclasses import dataclass, field
from typing import Callable, Sequence

from dmp_generator.generator import Generator
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_tracker import ObstacleTracker
import numpy as np
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim
from visualization_msgs.msg import MarkerArray

DT = 0.01

#: True obstacles at a time, s: ellipsoids with their true velocities.
Scene = Callable[[float], Sequence[Ellipsoid]]
#: Reference at a time, s, given tool0's measured position (3,) m (DMP feedback).
Reference = Callable[[float, np.ndarray], Target]


@dataclass
class LoopResult:
    """What a closed-loop run measured.

    Attributes:
        min_clearance: smallest ground-truth clearance over every physics step, m.
        contact_steps: physics steps with at least one robot-obstacle contact.
        last_contact: time of the last of them, s (-inf when none).
        clearance: (ticks,) least ground-truth clearance over each tick's physics steps, m.
        commands: (ticks, 6) commands sent, rad/s.
        tool: (ticks, 3) tool0 positions, m.
        obstacles_seen: the controller's obstacles at the last tick.
    """

    min_clearance: float = np.inf
    contact_steps: int = 0
    last_contact: float = -np.inf
    clearance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    tool: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    obstacles_seen: list = field(default_factory=list)


def still(position: np.ndarray) -> Reference:
    """Hold tool0 at ``position`` (3,) m."""
    target = Target(np.asarray(position, dtype=float), np.zeros(3))
    return lambda t, tool: target


def dmp(generator: Generator, goal: np.ndarray) -> Reference:
    """Track ``generator``'s targets towards ``goal`` (3,) m, closing its loop on tool0."""
    started = []

    def reference(t: float, tool: np.ndarray) -> Target:
        if not started:
            generator.set_goal(goal, tool)
            started.append(t)
        position, velocity, _ = generator.step(tool, t)
        return Target(position, velocity)
    return reference


def run_loop(controller: Controller, q0: Sequence[float], reference: Reference, scene: Scene,
             duration: float, marker_rate: float = 20.0, latency: float = 0.05,
             noise: float = 0.0, seed: int = 0, mode: str = 'servo',
             goal: np.ndarray | None = None) -> LoopResult:
    """Run ``duration`` s of the loop at 100 Hz and return what it measured.

    Args:
        controller: the controller (reset here).
        q0: (6,) start, rad.
        reference: the target per tick.
        scene: the true obstacles at a time.
        duration: s.
        marker_rate: markers per second; each is stamped with the time its poses were sampled.
        latency: s from sampling a marker to the controller receiving it.
        noise: standard deviation, m, of the detector noise added to each sampled centre.
        seed: of the noise.
        mode: simulation mode.
        goal: (3,) the movement's goal, m, for fields with ``goal: movement``.
    """
    rng = np.random.default_rng(seed)
    sim = UR10Sim(mode=mode, q0=q0)
    controller.reset(q0)
    tracker = ObstacleTracker()
    in_flight: list[tuple[float, MarkerArray]] = []
    result = LoopResult()
    commands, tools, clearances = [], [], []
    period = 1.0 / marker_rate
    next_sample = 0.0
    shown = 0
    substeps = int(round(DT / TIMESTEP))
    for tick in range(int(round(duration / DT))):
        now = tick * DT
        while next_sample <= now + 1e-9:
            markers = MarkerArray()
            obstacles = list(scene(next_sample))
            stamp = conversions.seconds_to_stamp(next_sample + 1.0)
            # An obstacle that left the scene is deleted, as a perception system would.
            markers.markers.extend(conversions.delete_marker('obstacles', i, stamp)
                                   for i in range(len(obstacles), shown))
            shown = len(obstacles)
            for i, obstacle in enumerate(obstacles):
                sampled = Ellipsoid(center=obstacle.center + rng.normal(0.0, noise, 3)
                                    if noise else obstacle.center,
                                    semi_axes=obstacle.semi_axes, rotation=obstacle.rotation)
                markers.markers.append(conversions.ellipsoid_to_marker(sampled, i, stamp))
            in_flight.append((next_sample + latency, markers))
            next_sample += period
        while in_flight and in_flight[0][0] <= now + 1e-9:
            tracker.apply(in_flight.pop(0)[1], now + 1.0)
        seen = tracker.obstacles(now + 1.0)
        _, q, _ = sim.state()
        output = controller.step(q, reference(now, sim.tool0_pose()[0]), seen, now, goal=goal)
        sim.set_command(output.command)
        commands.append(output.command)
        tools.append(output.end_effector.position)
        # The simulation moves each obstacle at its velocity: exact for scenes of constant
        # velocity within a tick.
        sim.set_obstacles(list(scene(now)))
        least = np.inf
        for k in range(substeps):
            sim.step(TIMESTEP)
            least = min(least, sim.clearance())
            if sim.contacts() > 0:
                result.contact_steps += 1
                result.last_contact = now + (k + 1) * TIMESTEP
        clearances.append(least)
        result.min_clearance = min(result.min_clearance, least)
        result.obstacles_seen = seen
    result.commands = np.array(commands)
    result.tool = np.array(tools)
    result.clearance = np.array(clearances)
    return result
