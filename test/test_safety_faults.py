"""Faults (issue 9): states stop, the controller dies, the recorder is killed, the solver caps.

Real nodes, real MuJoCo, real MCAP files; the solver fault is the real solver made to report
its iteration cap hit on every call.
"""

import dataclasses
import io
import os
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from dmp_generator import mcap_reader
from hqp_controller.controller import Controller
from hqp_controller.hqp import HQPResult, HQPSolver
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
from mcap.exceptions import McapError
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from ros_graph import Q0, RosGraph, START
from safety_graph import check_commands
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAR_GOAL = START + np.array([-0.6, 0.3, 0.4])


def _moving(user: object, qd_max: np.ndarray, fraction: float = 0.1) -> bool:
    return bool(user.commands) and np.max(np.abs(user.commands[-1][1]) / qd_max) > fraction


def test_states_stop_then_a_restarted_driver_resumes_cleanly(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=False, publish_clock=False)
    controller = graph.controller(sim_time=False, mode='attractor', state_timeout=0.05)
    user = graph.user(sim_time=False)
    robot = controller.controller.robot
    step = robot.qdd_max[0] * controller.controller.dt
    assert graph.spin_until(lambda: len(user.commands) > 10, 20.0)
    user.send_goal(FAR_GOAL)
    assert graph.spin_until(lambda: _moving(user, robot.qd_max), 20.0)
    q_stop = sim.sim.state()[1]
    graph.remove(sim)
    # Waited for, not timed: a loaded machine skips cycles, and the ramp takes more wall time.
    assert graph.spin_until(lambda: np.all(user.commands[-1][1] == 0.0) and user.status[-1].level
                            == DiagnosticStatus.ERROR, 60.0), 'not at rest without states'
    assert 'joint states' in user.status[-1].message
    assert controller.counters['stale_ticks'] > 0
    # A restarted driver: a new sim whose stamps start again from zero, where the arm stopped.
    resumed_at = user.now()
    restarted = graph.sim(lockstep=False, publish_clock=False, initial_q=[float(v) for v in
                                                                          q_stop])
    assert graph.spin_until(lambda: user.values().get('watchdog') == 'ok', 20.0)
    assert graph.spin_until(lambda: np.linalg.norm(
        restarted.sim.tool0_pose()[0] - FAR_GOAL) < 0.05, 30.0), 'did not resume to the goal'
    commands = np.array([c for _, c in user.commands])
    check_commands(commands, robot.qd_max, step)
    times = np.array([t for t, _ in user.commands])
    after = commands[times > resumed_at]
    assert np.max(np.abs(after[0])) <= step + 1e-9, 'resumed with a jump'
    counters = controller.counters
    # On a shared machine a slow spin may trip the watchdog again: each trip is a clean stop.
    assert counters['watchdog_stops'] >= 1 and counters['backwards_joint_states'] == 0
    # Waited for: a trip in the last period may be the latest status; it must clear again.
    assert graph.spin_until(lambda: user.status[-1].level != DiagnosticStatus.ERROR, 30.0)


@pytest.mark.parametrize('timeout', [0.1, 0.0])
def test_controller_dies_and_the_bridge_command_timeout_brings_the_arm_to_rest(
        graph: RosGraph, timeout: float) -> None:
    deceleration = 5.0
    sim = graph.sim(lockstep=False, publish_clock=False, command_timeout=timeout,
                    timeout_deceleration=deceleration)
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    qd_max = controller.controller.robot.qd_max
    assert graph.spin_until(lambda: len(user.commands) > 10, 20.0)
    user.send_goal(FAR_GOAL)
    assert graph.spin_until(lambda: _moving(user, qd_max, 0.15), 20.0)
    held = sim.sim.command
    graph.remove(controller)
    # The controller's loop thread may have sent its last commands just before it was removed:
    # they reach the sim within the next states.
    graph.spin_until(lambda: False, 0.05)
    died = len(user.joint_states) + 2
    assert graph.spin_until(lambda: len(user.joint_states) > died + 250, 20.0)
    states = [msg for _, msg in user.joint_states[died:]]
    velocities = np.array([list(msg.velocity) for msg in states])
    positions = np.array([list(msg.position) for msg in states])
    if timeout == 0.0:
        # The real UR forward velocity controller: the last command holds forever (the
        # controller's loop thread may have sent one more after ``held`` was read).
        np.testing.assert_allclose(velocities[-1], user.commands[-1][1], atol=1e-12)
        assert np.max(np.abs(positions[-1] - positions[-50])) > 0.01
        return
    # Kinematic sim: the joint velocity is the command in force, ramped at the deceleration.
    assert np.max(np.abs(velocities[0])) > 0.1
    period = 1.0 / 125.0
    drops = np.abs(velocities[:-1]) - np.abs(velocities[1:])
    assert np.all(drops <= deceleration * period + 1e-9), 'ramp faster than the deceleration'
    at_rest = np.flatnonzero(np.all(velocities == 0.0, axis=1))
    assert len(at_rest) > 0, 'the arm never came to rest'
    ramp = timeout + np.max(np.abs(held)) / deceleration
    assert at_rest[0] * period <= ramp + 0.05
    assert np.all(velocities[at_rest[0]:] == 0.0)
    np.testing.assert_array_equal(positions[-1], positions[at_rest[0]])


class CappedSolver(HQPSolver):
    """The real solver, made to report its iteration cap hit on every call (fault injection)."""

    def solve(self, levels: list) -> HQPResult:
        result = super().solve(levels)
        return dataclasses.replace(result, converged=False, iterations=self.max_iterations)


@pytest.mark.parametrize('policy', ['predict', 'hold', 'zero'])
def test_iteration_cap_every_tick_for_5_s_keeps_commands_bounded_and_smooth(
        policy: str) -> None:
    controller = Controller('table_4_4', safe_exit=policy, max_iterations=1)
    controller.solver = CappedSolver(6, max_iterations=1)
    robot, dt = controller.robot, controller.dt
    step = robot.qdd_max * dt
    q = np.array(Q0)
    moving = np.array([0.8, -0.6, 0.9, 0.5, -0.7, 0.4])
    controller.reset(q, moving)
    sphere = Ellipsoid.sphere(START + [0.0, 0.25, 0.0], 0.1)
    commands = [moving]
    for k in range(500):
        target = Target(START + [0.0, 0.2 * np.sin(k * dt), 0.0], [0.0, 0.2, 0.0])
        output = controller.step(q, target, [sphere], k * dt)
        assert output.diagnostics['safe_exit'] and not output.diagnostics['converged']
        commands.append(output.command)
        q = q + output.command * dt
    commands = np.array(commands)
    check_commands(commands[1:], robot.qd_max, step[0], moving)
    # Smooth: bounded acceleration and no chattering of its sign at full rate.
    accelerations = np.diff(commands, axis=0) / dt
    assert np.all(np.abs(np.diff(accelerations, axis=0)) <= 2.0 * robot.qdd_max + 1e-6)
    assert controller.safe_exit_count == 500
    # After safe_exit_ticks of the policy the zero exit stops the arm as fast as allowed.
    ticks = controller.config.safe_exit_ticks
    stop = ticks + int(np.ceil(np.max(np.abs(commands[ticks]) / step))) + 1
    assert np.all(commands[stop:] == 0.0), 'not at rest'
    travel = np.abs(q - np.array(Q0))
    assert np.all(travel <= np.abs(moving) * (ticks + 1) * dt + moving ** 2 / robot.qdd_max
                  + 0.1), travel
    assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)


def test_iteration_cap_on_the_running_controller_node_is_reported(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='attractor')
    user = graph.user()
    assert graph.spin_until(lambda: sim.sim_time >= 0.05, 30.0)
    user.send_goal(FAR_GOAL)
    qd_max = controller.controller.robot.qd_max
    assert graph.spin_until(lambda: _moving(user, qd_max, 0.1), 30.0)
    capped_from = len(user.commands)
    controller.controller.solver = CappedSolver(6, max_iterations=1)
    assert graph.spin_until(lambda: len(user.commands) >= capped_from + 500, 120.0)
    robot = controller.controller.robot
    commands = np.array([c for _, c in user.commands])
    check_commands(commands, robot.qd_max, robot.qdd_max[0] * controller.controller.dt)
    assert np.all(commands[capped_from + 100:] == 0.0), 'the arm was not brought to rest'
    assert user.status[-1].level == DiagnosticStatus.WARN
    assert "safe exit 'zero'" in user.status[-1].message
    assert int(user.values()['safe_exit_streak']) >= 400


def _complete_chunk_messages(path: str) -> int:
    """Count the messages in the complete chunks of a possibly cut MCAP file."""
    with open(path, 'rb') as stream:
        data = stream.read()
    count = 0
    try:
        for record in StreamReader(io.BytesIO(data), emit_chunks=True,
                                   skip_magic=False).records:
            if isinstance(record, Chunk):
                count += sum(isinstance(r, Message) for r in breakup_chunk(record))
    except (McapError, EOFError, ValueError):
        pass  # the cut: what follows the last complete record is lost by design
    return count


def test_sigkill_while_recording_keeps_every_complete_chunk(tmp_path: object) -> None:
    from graph_samples import SpinningContext, wait_for
    path = str(tmp_path / 'killed_mid_run.mcap')
    process = subprocess.Popen(
        [sys.executable, '-m', 'hqp_dmp_ros.recorder', '-o', path, '--topics', '/sim/clearance',
         '--chunk-size', '2000', '--flush-period', '0.2'],
        cwd=ROOT, env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ros = SpinningContext()
    try:
        node = ros.node('feed_mid_run')
        publisher = node.create_publisher(Float64, '/sim/clearance', 1000)
        assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=30.0)
        published = 0
        # Fed until 100 messages are in complete chunks on disk (waited for, not timed: the
        # recorder may be slow to start on a loaded machine), then some more, half a chunk.
        deadline = time.monotonic() + 120.0
        flushed = 0
        while flushed < 100 and time.monotonic() < deadline:
            for _ in range(20):
                publisher.publish(Float64(data=float(published)))
                published += 1
                time.sleep(0.002)
            flushed = _complete_chunk_messages(path) if os.path.exists(path) else 0
        assert flushed >= 100, f'the recorder flushed {flushed} messages'
        for _ in range(20):
            publisher.publish(Float64(data=float(published)))
            published += 1
            time.sleep(0.002)
        # Killed while messages are still arriving and a chunk is half full.
        process.send_signal(signal.SIGKILL)
        for _ in range(50):
            publisher.publish(Float64(data=float(published)))
            published += 1
        process.communicate(timeout=20)
    finally:
        process.kill()
        ros.shutdown()
    assert process.returncode == -signal.SIGKILL
    assert not mcap_reader.has_summary(path)
    values = [deserialize_message(m.data, Float64).data
              for m in mcap_reader.iter_messages(path, ['/sim/clearance'])]
    complete = _complete_chunk_messages(path)
    assert len(values) == complete, (len(values), complete)
    # In order and without gaps from the first message: nothing lost before the last flush.
    assert values == [float(v) for v in range(int(values[0]), int(values[0]) + len(values))]
    # Nothing already flushed is lost (not a share of what was sent: how far the recorder got
    # behind depends on the machine's load).
    assert len(values) >= flushed, (len(values), flushed)
