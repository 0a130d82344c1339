"""Benchmark a ``Controller.step`` with the 6-D pose task against a mink pose step, same run.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/pose_tick.py [--ticks 3000] [--warmup 200]
        [--output bench/results/pose_tick.md]

Scene (issue 18): bench/tick.py's UR10, its two overlapping spheres and its 100 Hz target
sweeping through them, now with an orientation: tool0 pointing down (its start orientation)
turned about the vertical by 0.4 sin(2 pi t / 8 s) rad, with the matching angular velocity.
Ours: the ``pose_tracking`` preset (safety bounds / collision avoidance of tool0, the links, the
pedestal and the floor / adaptive stream / 6-D pose task, position and orientation /
posture). Each tick is integrated kinematically (q += qd dt). At every tick, at the same q and
target, one mink step is timed right after ours: ``FrameTask`` on tool0 with position and
orientation costs 1, ``PostureTask``, ``ConfigurationLimit``, ``VelocityLimit`` and
``CollisionAvoidanceLimit`` between the robot's meshes and the spheres, DAQP (bench/tick.py's
``MinkStep`` with the orientation cost on). mink has no strict priorities and no acceleration
bound. A third step at the same q, ``table_4_4_smooth`` (the same stack with the position task
alone) given the target's position, measures what the orientation rows add. The garbage
collector is paused while timing.
"""

import argparse
import gc
import math
import os
import sys
import time
from typing import Dict

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller import rotations  # noqa: E402
from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import mink  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, machine_line, publish  # noqa: E402
from tick import _stats, MinkStep, PERIOD, SEED, SPHERES, START, target_at  # noqa: E402
from ur10_sim_bridge.model import PEDESTAL_HEIGHT  # noqa: E402

YAW = 0.4


def pose_target(t: float, start: np.ndarray) -> Target:
    """bench/tick.py's target with tool0's start orientation turned about the vertical."""
    point = target_at(t)
    phase = 2.0 * math.pi * t / PERIOD
    yaw, rate = YAW * math.sin(phase), YAW * math.cos(phase) * 2.0 * math.pi / PERIOD
    orientation = rotations.multiply(rotations.exp(np.array([0.0, 0.0, 0.5 * yaw])), start)
    return Target(point.position, point.velocity, orientation, [0.0, 0.0, rate])


def mink_pose_step(baseline: MinkStep, q: np.ndarray, target: Target, dt: float) -> np.ndarray:
    """One mink step towards the full pose of ``target`` (world = base_link + pedestal)."""
    baseline.configuration.update(q)
    x, y, z, w = target.orientation
    rotation = mink.SO3(np.array([w, x, y, z]))
    baseline.task.set_target(mink.SE3.from_rotation_and_translation(
        rotation, target.position + np.array([0.0, 0.0, PEDESTAL_HEIGHT])))
    return mink.solve_ik(baseline.configuration, [baseline.task, baseline.posture], dt, 'daqp',
                         limits=baseline.limits)


def run(ticks: int, warmup: int) -> Dict[str, object]:
    """Run the closed loop and time both steps at every tick after ``warmup``."""
    controller = Controller('pose_tracking')
    twin = Controller('table_4_4_smooth')
    dt = controller.dt
    q = controller.robot.inverse_position(START, SEED)
    kinematics = controller.robot.forward(q)
    start = kinematics.tool_quaternion.copy()
    baseline = MinkStep(controller.robot.qd_max)
    baseline.task.set_orientation_cost(1.0)
    baseline.set_posture(q)
    # Both tool frames are the same frame: the site's world rotation is tool0's in base_link.
    site = baseline.configuration.get_transform_frame_to_world('tool0', 'site')
    site_rotation = site.rotation().as_matrix()
    if not np.allclose(site_rotation, kinematics.tool_rotation, atol=1e-6):
        raise RuntimeError('the MuJoCo tool0 site and the Pinocchio tool0 frame disagree')
    ours, theirs, solver, position_only = [], [], [], []
    position_error, orientation_error, safe_exits = [], [], 0
    gc.disable()
    try:
        for k in range(warmup + ticks):
            t = k * dt
            target = pose_target(t, start)
            started = time.perf_counter_ns()
            output = controller.step(q, target, SPHERES, t)
            middle = time.perf_counter_ns()
            mink_pose_step(baseline, q, target, dt)
            ended = time.perf_counter_ns()
            twin.step(q, Target(target.position, target.velocity), SPHERES, t)
            last = time.perf_counter_ns()
            if k >= warmup:
                ours.append((middle - started) / 1e3)
                theirs.append((ended - middle) / 1e3)
                position_only.append((last - ended) / 1e3)
                solver.append(output.diagnostics['solve_time_us'])
                safe_exits += int(bool(output.diagnostics['safe_exit']))
                position_error.append(float(np.linalg.norm(output.end_effector.position
                                                           - target.position)))
                orientation_error.append(rotations.angle_between(
                    output.end_effector.orientation, target.orientation))
            q = q + output.command * dt
    finally:
        gc.enable()
    return {'ours': _stats(ours), 'mink': _stats(theirs), 'solver': _stats(solver),
            'position_only': _stats(position_only),
            'ticks': ticks, 'safe_exits': safe_exits,
            'position_error_mm': _stats([1e3 * e for e in position_error]),
            'orientation_error_deg': _stats([math.degrees(e) for e in orientation_error])}


def report(result: Dict[str, object], command: str) -> str:
    """Format the result as the markdown of ``bench/results/pose_tick.md``."""
    ours, theirs, solver = result['ours'], result['mink'], result['solver']
    twin = result['position_only']
    position, orientation = result['position_error_mm'], result['orientation_error_deg']
    lines = [
        '# Controller tick with the pose task vs a mink pose step (UR10)',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        "Scene: bench/tick.py's UR10, two spheres and target sweep, with an orientation "
        f'target (tool0 down, turned about the vertical by {YAW} sin(2 pi t / 8 s) rad). Ours: '
        'the pose_tracking stack (bounds / avoidance of tool0, links, pedestal, floor / stream '
        '/ 6-D pose / posture). Baseline at the same q and target, timed right after each '
        'tick: mink FrameTask (position and orientation costs 1) + PostureTask + '
        'Configuration/Velocity limits + CollisionAvoidanceLimit, DAQP.',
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
        f"Ratio of medians ours / mink: {ours['median'] / theirs['median']:.2f} "
        f"(p99: {ours['p99'] / theirs['p99']:.2f}); pose / position-only tick: "
        f"{ours['median'] / twin['median']:.2f}.",
        '',
        "Our closed loop's tracking, tool0 against the target of the same tick (the target "
        'moves on while the command acts, and the stream bends the path at the spheres): '
        f"position {position['median']:.1f} mm median, {position['p99']:.1f} mm p99; "
        f"orientation {orientation['median']:.2f} deg median, {orientation['p99']:.2f} deg p99.",
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--ticks', type=int, default=3000)
    parser.add_argument('--warmup', type=int, default=200)
    parser.add_argument('--output', default=os.path.join(ROOT, 'bench', 'results',
                                                         'pose_tick.md'))
    args = parser.parse_args()
    if args.ticks < 1 or args.warmup < 0:
        raise ValueError('--ticks must be >= 1 and --warmup >= 0')
    command = command_line(__file__)
    publish(report(run(args.ticks, args.warmup), command), args.output)


if __name__ == '__main__':
    main()
