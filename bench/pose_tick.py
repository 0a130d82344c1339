"""Benchmark a ``Controller.step`` with the 6-D pose task against a mink pose step, same run.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/pose_tick.py [--ticks 3000] [--warmup 200]
        [--robots ur10 panda] [--output bench/results/pose_tick.md]

Scene (issue 18), per robot: on the UR10, bench/tick.py's two overlapping spheres and its 100 Hz
target sweeping through them; on the Panda (shorter reach, 7 joints) the same scene scaled to
its workspace (``SCENES``). The target has an orientation: the tool frame pointing down (its
start orientation) turned about the vertical by 0.4 sin(2 pi t / 8 s) rad, with the matching
angular velocity.
Ours: the ``pose_tracking`` preset (safety bounds / collision avoidance of tool0, the links, the
pedestal and the floor / adaptive stream / 6-D pose task, position and orientation /
posture). Each tick is integrated kinematically (q += qd dt). At every tick, at the same q and
target, one mink step is timed right after ours: ``FrameTask`` on tool0 with position and
orientation costs 1, ``PostureTask``, ``ConfigurationLimit``, ``VelocityLimit`` and
``CollisionAvoidanceLimit`` between the robot's meshes and the spheres, DAQP (bench/tick.py's
``MinkStep`` for any arm, with the orientation cost on). mink has no strict priorities and no
acceleration bound. A third step at the same q, ``table_4_4_smooth`` (the same stack with the
position task alone) given the target's position, measures what the orientation rows add. The
garbage collector is paused while timing.
"""

import gc
import math
import os
import sys
import time
from typing import Dict, List, NamedTuple, Sequence

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller import rotations  # noqa: E402
from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_controller.robot_description import load, RobotDescription  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import mink  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, machine_line, positive, publish, report_parser  # noqa: E402
from tick import _stats, mink_scene, PERIOD, SEED, SPHERES, START  # noqa: E402
from ur10_sim_bridge.model import build_model, ModelIndex, PEDESTAL_HEIGHT  # noqa: E402

YAW = 0.4


class Scene(NamedTuple):
    """Where a robot's target sweeps: start (3,) m, sweep along y (m), IK seed (n,) rad."""

    start: np.ndarray
    sweep: float
    seed: np.ndarray
    spheres: List[Ellipsoid]


#: The UR10's is bench/tick.py's scene; the Panda's is scaled to its reach (0.95 m from the
#: shoulder, the UR10's 1.34 m), the target passing 3 cm inside the spheres' tops as it does on
#: the UR10.
SCENES = {
    'ur10': Scene(START, 0.4, SEED, SPHERES),
    'panda': Scene(np.array([0.45, -0.2, 0.45]), 0.3, np.array(load('panda').rest),
                   [Ellipsoid.sphere((0.52, 0.1, 0.37), 0.11, name='outer'),
                    Ellipsoid.sphere((0.38, 0.1, 0.37), 0.11, name='inner')]),
}


class MinkPoseStep:
    """One weighted differential-IK step of mink on ``description``'s sim model and spheres."""

    def __init__(self, description: RobotDescription, qd_max: np.ndarray,
                 spheres: Sequence[Ellipsoid]) -> None:
        self.model = build_model(description)
        self.configuration, self.limits = mink_scene(
            self.model, ModelIndex.of(self.model, description), spheres, qd_max)
        self.frame = description.tool_frame
        self.task = mink.FrameTask(self.frame, 'site', position_cost=1.0, orientation_cost=1.0)
        self.posture = mink.PostureTask(self.model, cost=1e-3)

    def set_posture(self, q: np.ndarray) -> None:
        """Use ``q`` (n,) rad as the posture task's target."""
        self.configuration.update(q)
        self.posture.set_target_from_configuration(self.configuration)


def pose_target(t: float, start: np.ndarray, scene: Scene = SCENES['ur10']) -> Target:
    """Return the scene's target sweep, the tool's start orientation turned about the vertical."""
    phase = 2.0 * math.pi * t / PERIOD
    position = scene.start + np.array([0.0, scene.sweep * (1.0 - math.cos(phase)), 0.0])
    velocity = np.array([0.0, scene.sweep * math.sin(phase) * 2.0 * math.pi / PERIOD, 0.0])
    point = Target(position, velocity)
    yaw, rate = YAW * math.sin(phase), YAW * math.cos(phase) * 2.0 * math.pi / PERIOD
    orientation = rotations.multiply(rotations.exp(np.array([0.0, 0.0, 0.5 * yaw])), start)
    return Target(point.position, point.velocity, orientation, [0.0, 0.0, rate])


def mink_pose_step(baseline: MinkPoseStep, q: np.ndarray, target: Target,
                   dt: float) -> np.ndarray:
    """One mink step towards the full pose of ``target`` (world = base frame + pedestal)."""
    baseline.configuration.update(q)
    x, y, z, w = target.orientation
    rotation = mink.SO3(np.array([w, x, y, z]))
    baseline.task.set_target(mink.SE3.from_rotation_and_translation(
        rotation, target.position + np.array([0.0, 0.0, PEDESTAL_HEIGHT])))
    return mink.solve_ik(baseline.configuration, [baseline.task, baseline.posture], dt, 'daqp',
                         limits=baseline.limits)


def run(ticks: int, warmup: int, robot: str = 'ur10') -> Dict[str, object]:
    """Run the closed loop of ``robot`` and time both steps at every tick after ``warmup``."""
    scene = SCENES[robot]
    controller = Controller('pose_tracking', robot=robot)
    twin = Controller('table_4_4_smooth', robot=robot)
    dt = controller.dt
    q = controller.robot.inverse_position(scene.start, scene.seed)
    kinematics = controller.robot.forward(q)
    start = kinematics.tool_quaternion.copy()
    baseline = MinkPoseStep(controller.robot.description, controller.robot.qd_max,
                            scene.spheres)
    baseline.set_posture(q)
    # Both tool frames are the same frame: the site's world rotation is the tool's in the base.
    site = baseline.configuration.get_transform_frame_to_world(baseline.frame, 'site')
    site_rotation = site.rotation().as_matrix()
    if not np.allclose(site_rotation, kinematics.tool_rotation, atol=1e-6):
        raise RuntimeError('the MuJoCo tool site and the Pinocchio tool frame disagree')
    ours, theirs, solver, position_only = [], [], [], []
    # Thread CPU time beside the wall time: on a shared machine whose CPU quota throttles the
    # process, a throttled wait lands in whichever step is running (mostly the longer one).
    cpu: Dict[str, List[float]] = {'ours': [], 'mink': [], 'position_only': []}
    position_error, orientation_error, safe_exits = [], [], 0
    gc.disable()
    try:
        for k in range(warmup + ticks):
            t = k * dt
            target = pose_target(t, start, scene)
            started, started_cpu = time.perf_counter_ns(), time.thread_time_ns()
            output = controller.step(q, target, scene.spheres, t)
            middle, middle_cpu = time.perf_counter_ns(), time.thread_time_ns()
            mink_pose_step(baseline, q, target, dt)
            ended, ended_cpu = time.perf_counter_ns(), time.thread_time_ns()
            twin.step(q, Target(target.position, target.velocity), scene.spheres, t)
            last, last_cpu = time.perf_counter_ns(), time.thread_time_ns()
            if k >= warmup:
                ours.append((middle - started) / 1e3)
                theirs.append((ended - middle) / 1e3)
                position_only.append((last - ended) / 1e3)
                cpu['ours'].append((middle_cpu - started_cpu) / 1e3)
                cpu['mink'].append((ended_cpu - middle_cpu) / 1e3)
                cpu['position_only'].append((last_cpu - ended_cpu) / 1e3)
                solver.append(output.diagnostics['solve_time_us'])
                safe_exits += int(bool(output.diagnostics['safe_exit']))
                position_error.append(float(np.linalg.norm(output.end_effector.position
                                                           - target.position)))
                orientation_error.append(rotations.angle_between(
                    output.end_effector.orientation, target.orientation))
            q = q + output.command * dt
    finally:
        gc.enable()
    return {'robot': robot, 'ours': _stats(ours), 'mink': _stats(theirs),
            'solver': _stats(solver),
            'position_only': _stats(position_only),
            'cpu': {name: _stats(values) for name, values in cpu.items()},
            'ticks': ticks, 'safe_exits': safe_exits,
            'position_error_mm': _stats([1e3 * e for e in position_error]),
            'orientation_error_deg': _stats([math.degrees(e) for e in orientation_error])}


def section(result: Dict[str, object]) -> List[str]:
    """Format one robot's result: its table, ratios and tracking."""
    ours, theirs, solver = result['ours'], result['mink'], result['solver']
    twin, cpu = result['position_only'], result['cpu']
    position, orientation = result['position_error_mm'], result['orientation_error_deg']
    return [
        f"## {result['robot']}",
        '',
        f"{result['ticks']} timed ticks; safe exits {result['safe_exits']}.",
        '',
        '| step | median (us) | p99 (us) | mean (us) |',
        '|---|---|---|---|',
        f"| Controller.step, pose_tracking (ours) | {ours['median']:.0f} | {ours['p99']:.0f} | "
        f"{ours['mean']:.0f} |",
        f"| of which HQPSolver.solve | {solver['median']:.0f} | {solver['p99']:.0f} | "
        f"{solver['mean']:.0f} |",
        f"| mink pose step (baseline) | {theirs['median']:.0f} | {theirs['p99']:.0f} | "
        f"{theirs['mean']:.0f} |",
        f"| Controller.step, table_4_4_smooth, position only | {twin['median']:.0f} | "
        f"{twin['p99']:.0f} | {twin['mean']:.0f} |",
        '',
        f"Ratio ours / mink (wall): median {ours['median'] / theirs['median']:.2f}, "
        f"p99 {ours['p99'] / theirs['p99']:.2f}; pose / position-only tick: "
        f"{ours['median'] / twin['median']:.2f}.",
        '',
        '| thread CPU time | median (us) | p99 (us) | mean (us) |',
        '|---|---|---|---|',
        *[f"| {label} | {cpu[key]['median']:.0f} | {cpu[key]['p99']:.0f} | "
          f"{cpu[key]['mean']:.0f} |"
          for key, label in (('ours', 'Controller.step, pose_tracking (ours)'),
                             ('mink', 'mink pose step (baseline)'),
                             ('position_only', 'Controller.step, table_4_4_smooth'))],
        '',
        f"Ratio ours / mink (CPU): median {cpu['ours']['median'] / cpu['mink']['median']:.2f}, "
        f"p99 {cpu['ours']['p99'] / cpu['mink']['p99']:.2f}.",
        '',
        "Our closed loop's tracking, the tool frame against the target of the same tick (the "
        'target moves on while the command acts, and the stream bends the path at the spheres): '
        f"position {position['median']:.1f} mm median, {position['p99']:.1f} mm p99; "
        f"orientation {orientation['median']:.2f} deg median, {orientation['p99']:.2f} deg p99.",
        '',
    ]


def report(results: Sequence[Dict[str, object]], command: str) -> str:
    """Format the results as the markdown of ``bench/results/pose_tick.md``."""
    robots = ', '.join(str(result['robot']) for result in results)
    lines = [
        f'# Controller tick with the pose task vs a mink pose step ({robots})',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        "Scene: bench/tick.py's two spheres and target sweep (on the Panda scaled to its "
        'reach, bench/pose_tick.py SCENES), with an orientation target (the tool frame down, '
        f'turned about the vertical by {YAW} sin(2 pi t / 8 s) rad). Ours: the pose_tracking '
        'stack (bounds / avoidance of the tool, links, pedestal, floor / stream / 6-D pose / '
        'posture). Baseline at the same q and target, timed right after each tick: mink '
        'FrameTask (position and orientation costs 1) + PostureTask + Configuration/Velocity '
        'limits + CollisionAvoidanceLimit, DAQP. The robots run one after the other in the '
        'same process; each ratio compares steps timed at the same ticks. Wall times include '
        'the waits of a process the shared machine throttles (they land mostly in the longer '
        'step); thread CPU times do not, so their ratios are the comparison. The position-only '
        'stack (table_4_4_smooth) also has the self_avoidance level.',
        '',
        f'Load average (1 min) at the end: {os.getloadavg()[0]:.1f}.',
        '',
    ]
    for result in results:
        lines += section(result)
    return '\n'.join(lines)


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = report_parser(__doc__, 'pose_tick.md')
    parser.add_argument('--ticks', type=positive(), default=3000)
    parser.add_argument('--warmup', type=positive(allow_zero=True), default=200)
    parser.add_argument('--robots', nargs='+', default=['ur10', 'panda'], choices=sorted(SCENES))
    args = parser.parse_args()
    command = command_line(__file__)
    results = [run(args.ticks, args.warmup, robot) for robot in args.robots]
    publish(report(results, command), args.output)


if __name__ == '__main__':
    main()
