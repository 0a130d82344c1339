"""hqp-dmp sweep: seeded scene generation, classification, a 20-scene campaign, Ray on loopback.

The campaign tests assert that the table counts what the scenes' own results say, that a
written worst scene reruns to the same summary through ``hqp-dmp run``'s code path, and that its
avoidable scenes touch nothing (since moving obstacles are drawn seen coming,
``hqp_dmp.seen_coming``: before, sweep_7_0012 of 4 s started with all four of its moving
obstacles inside the braking envelope of the arm at rest, and two of them pinched the upper arm).
"""

import importlib.util
import json
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

from hqp_dmp import cli, scenes
from hqp_dmp.run import run
from hqp_dmp.scenario import Scenario
from hqp_dmp.sweep import (CLASSES, isolated_ros, main, prepare_scene, settle_time,
                           SUCCESS_DISTANCE, sweep, tabulate)
import numpy as np
import pytest

SEED = 7
# tool0 at (0.53, 0.57, -0.47) m, as in config/scenarios/avoid_vortex.yaml.
Q_ARC_START = (0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0)
CAMPAIGN_SCENES = 20
CAMPAIGN_DURATION = 4.0


@pytest.fixture(scope='module')
def workspace() -> scenes.Workspace:
    return scenes.Workspace()


@pytest.fixture(scope='module')
def drawn(workspace) -> list[scenes.Scene]:
    return [scenes.generate_scene(SEED, i, 12.0, '', workspace) for i in range(40)]


def test_scenes_are_reproducible_and_independent_of_the_count(drawn, workspace) -> None:
    assert scenes.generate(5, SEED) == drawn[:5]
    assert scenes.generate_scene(SEED, 17, 12.0, '', workspace) == drawn[17]
    assert scenes.generate_scene(SEED + 1, 17, 12.0, '', workspace) != drawn[17]


def test_scene_parameters_stay_in_their_ranges(drawn) -> None:
    counts = [len(scene.obstacles) for scene in drawn]
    assert min(counts) >= scenes.COUNT_RANGE[0] and max(counts) <= scenes.COUNT_RANGE[1]
    assert len(set(counts)) >= 4
    obstacles = [o for scene in drawn for o in scene.obstacles]
    axes = np.array([o.semi_axes for o in obstacles])
    assert axes.min() >= scenes.RADIUS_RANGE[0] and axes.max() <= scenes.RADIUS_RANGE[1]
    speeds = [np.linalg.norm(o.velocity) for o in obstacles if o.moving]
    assert speeds and min(speeds) >= scenes.SPEED_RANGE[0] - 1e-3
    assert max(speeds) <= scenes.MAX_SPEED + 1e-3
    assert any(not o.moving for o in obstacles)
    assert any(o.is_sphere for o in obstacles) and any(not o.is_sphere for o in obstacles)
    assert {scene.mode for scene in drawn} == {'tracking', 'attractor'}
    assert any(scene.goal_inside for scene in drawn)
    assert not all(scene.goal_inside for scene in drawn)


def test_starts_and_goals_are_reachable_and_clear(drawn) -> None:
    # A workspace of its own: the check must not lean on the generator's state.
    checker = scenes.Workspace()
    for scene in drawn:
        for q in (scene.initial_q, scene.goal_q):
            assert np.all(np.asarray(q) > checker.q_min) and np.all(np.asarray(q) < checker.q_max)
            tool = checker.set_q(q)
            reach = np.linalg.norm(tool - scenes.SHOULDER)
            assert scenes.REACH_RANGE[0] <= reach <= scenes.REACH_RANGE[1]
            assert checker.environment_distance() >= scenes.CLEARANCE
            assert checker.self_distance() >= scenes.SELF_CLEARANCE
        np.testing.assert_allclose(checker.set_q(scene.goal_q), scene.goal, atol=1e-4)
        checker.set_q(scene.initial_q)
        start = [o.at(0.0) for o in scene.obstacles]
        assert checker.obstacle_distance(start) >= scenes.CLEARANCE
        static = [o for o in scene.obstacles if not o.moving]
        if static and not scene.goal_inside:
            checker.set_q(scene.goal_q)
            assert checker.obstacle_distance([o.at(0.0) for o in static]) >= scenes.CLEARANCE
        inside = [o for o in static
                  if np.linalg.norm(np.linalg.solve(
                      scenes.quaternion_matrix(o.orientation) * np.array(o.semi_axes),
                      np.asarray(scene.goal) - np.asarray(o.center))) < 1.0]
        assert bool(inside) == scene.goal_inside


def test_generated_classes_match_how_the_scenes_were_drawn(drawn, workspace) -> None:
    classes = [scenes.classify(scene, workspace) for scene in drawn]
    for scene, classification in zip(drawn, classes):
        assert classification.goal_free == (not scene.goal_inside)
        assert classification.start_clearance >= scenes.CLEARANCE
        assert 'start_in_contact' not in classification.reasons
    # Some moving obstacles are kept sweeping the column, most scenes are avoidable.
    avoidable = sum(c.avoidable for c in classes)
    assert len(drawn) // 2 < avoidable < len(drawn)


def test_scene_becomes_the_same_scenario(drawn) -> None:
    scene = next(s for s in drawn if s.mode == 'tracking' and any(o.moving for o in s.obstacles))
    scenario = Scenario.from_dict(scene.to_scenario_dict())
    assert scenario.parameters['controller']['mode'] == 'tracking'
    assert scenario.parameters['dmp_generator']['tau'] == scene.tau
    np.testing.assert_allclose(scenario.parameters['sim_bridge']['initial_q'], scene.initial_q)
    np.testing.assert_allclose(scenario.goals[-1].position, scene.goal)
    for t in (0.0, 1.5, 7.0):
        for ours, theirs in zip(scene.obstacles, scenario.obstacles_at(t)):
            np.testing.assert_allclose(theirs.center, ours.at(t).center, atol=1e-12)
            np.testing.assert_allclose(theirs.rotation, ours.at(t).rotation, atol=1e-9)
            np.testing.assert_allclose(theirs.semi_axes, ours.semi_axes)


def _scene(obstacles: tuple, goal=(0.53, 0.57, 0.3), duration: float = 10.0) -> scenes.Scene:
    return scenes.Scene(name='hand_made', seed=0, index=0, mode='attractor', duration=duration,
                        initial_q=Q_ARC_START, goal_q=Q_ARC_START, goal=goal,
                        obstacles=obstacles)


def _crossing(offset: float, radius: float = 0.1) -> scenes.SceneObstacle:
    """Return a sphere moving along +x at 0.3 m/s, ``offset`` m beside the column's axis."""
    return scenes.SceneObstacle(center=(-1.5, offset, -0.5), semi_axes=(radius,) * 3,
                                velocity=(0.3, 0.0, 0.0))


def test_sphere_sweeping_the_base_column_is_unavoidable(workspace) -> None:
    sweeping = scenes.classify(_scene((_crossing(0.0),)), workspace)
    assert not sweeping.avoidable
    assert sweeping.reasons == ('sweeps_base_column:obstacle_0',)
    assert sweeping.label == 'unavoidable, goal free'
    # The boundary is the sphere's radius plus the column's girth from the axis.
    just_in = scenes.classify(
        _scene((_crossing(0.1 + scenes.COLUMN_RADIUS - 0.005),)), workspace)
    just_out = scenes.classify(
        _scene((_crossing(0.1 + scenes.COLUMN_RADIUS + 0.005),)), workspace)
    assert not just_in.avoidable and just_out.avoidable
    # A sphere that would reach the column only after the run ends does not sweep it.
    late = scenes.classify(_scene((_crossing(0.0),), duration=4.0), workspace)
    assert late.avoidable


def test_start_in_contact_and_goal_inside_are_told_apart(workspace) -> None:
    on_tool = scenes.SceneObstacle(center=(0.53, 0.57, -0.47), semi_axes=(0.1, 0.1, 0.1))
    contact = scenes.classify(_scene((on_tool,)), workspace)
    assert contact.reasons == ('start_in_contact',) and contact.start_clearance < 0.0
    on_goal = scenes.SceneObstacle(center=(0.53, 0.57, 0.35), semi_axes=(0.3, 0.05, 0.05),
                                   orientation=(0.0, 0.0, 0.0, 1.0))
    blocked_goal = scenes.classify(_scene((on_goal,)), workspace)
    assert blocked_goal.avoidable and not blocked_goal.goal_free
    assert blocked_goal.label == 'avoidable, goal not free'
    # A flat ellipsoid 13 cm above the goal leaves it free.
    turned = scenes.SceneObstacle(center=(0.53, 0.57, 0.45), semi_axes=(0.05, 0.3, 0.02),
                                  orientation=(0.0, 0.0, 0.0, 1.0))
    assert scenes.classify(_scene((turned,)), workspace).goal_free
    # A moving obstacle that has left the goal by the arrival window leaves it free.
    passing = scenes.SceneObstacle(center=(0.53, 0.57, 0.3), semi_axes=(0.1, 0.1, 0.1),
                                   velocity=(0.0, 0.0, 0.5))
    assert scenes.classify(_scene((passing,)), workspace).goal_free


def test_bad_arguments_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match='duration'):
        scenes.generate_scene(0, 0, duration=0.5)
    with pytest.raises(ValueError, match='count'):
        scenes.generate(0, 0)
    assert main(['--scenes', '0', '--out', str(tmp_path)]) == 2
    assert main(['--stack', 'no_such_stack', '--out', str(tmp_path)]) == 2
    assert main(['--settle', '-1', '--out', str(tmp_path)]) == 2
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize('option, value', [('--settle', 'inf'), ('--settle', 'nan'),
                                           ('--duration', 'inf'),
                                           ('--duration', 'nan')])
def test_non_finite_times_are_refused_before_any_scene(tmp_path, capsys, option, value) -> None:
    # Through the ``hqp-dmp`` entry point, as a user types it: a clear error, exit 2, no
    # traceback and nothing run or written.
    assert cli.main(['sweep', option, value, '--out', str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert f'{option} must be a finite number' in error and 'Traceback' not in error
    assert not os.listdir(tmp_path)


def test_settle_time_refuses_non_finite_values() -> None:
    for settle in (float('nan'), float('inf'), -1.0):
        with pytest.raises(ValueError, match='settle'):
            settle_time(12.0, settle)
    assert settle_time(12.0, None) == 6.0 and settle_time(12.0, 0.0) == 0.0
    job = prepare_scene(SEED, 0, 4.0, settle=1.5)
    assert job['scenario']['duration'] == 5.5


@pytest.fixture(scope='module')
def campaign(tmp_path_factory) -> tuple[str, dict]:
    out = str(tmp_path_factory.mktemp('sweep'))
    outcome = sweep(CAMPAIGN_SCENES, SEED, out, jobs=2, duration=CAMPAIGN_DURATION,
                    worst_count=3)
    return out, outcome


def test_campaign_table_counts_the_scene_results(campaign) -> None:
    out, outcome = campaign
    with open(os.path.join(out, 'results.json'), encoding='utf-8') as stream:
        written = json.load(stream)
    rows = written['results']
    assert [row['index'] for row in rows] == list(range(CAMPAIGN_SCENES))
    assert written['table'] == json.loads(json.dumps(tabulate(rows)))
    for row in rows:
        assert row['success'] == (row['goal_error_m'] <= SUCCESS_DISTANCE and not row['stalled'])
        assert row['contact'] == (row['contact_steps'] > 0)
        assert row['success'] + row['stuck'] + row['blocked_reported'] + row['approaching'] == 1
        # Approaching at the end: not blocked, and still 1 cm closer over the last second.
        assert row['approaching'] == (not row['success'] and not row['blocked_reported'] and (
            row['summary']['approach_last_second_m'] or 0.0) >= SUCCESS_DISTANCE)
        if not row['stalled']:
            # Drawn for the duration, run for half of it more (the default settle time).
            assert outcome['meta']['settle_s'] == 0.5 * CAMPAIGN_DURATION
            assert row['sim_time_s'] == pytest.approx(1.5 * CAMPAIGN_DURATION, abs=0.011)
    table = written['table']
    for label in CLASSES:
        mine = [row for row in rows if row['label'] == label]
        assert table[label]['scenes'] == len(mine)
        assert table[label]['contacts'] == sum(row['contact_steps'] > 0 for row in mine)
        assert table[label]['success'] == sum(
            row['goal_error_m'] <= SUCCESS_DISTANCE and not row['stalled'] for row in mine)
        assert (table[label]['success'] + table[label]['stuck']
                + table[label]['blocked_reported'] + table[label]['approaching']) == len(mine)
        if mine:
            clearances = sorted(row['min_clearance_m'] for row in mine)
            assert table[label]['clearance_min'] == clearances[0]
            assert table[label]['clearance_median'] == pytest.approx(np.median(clearances))
    for key in ('scenes', 'success', 'contacts', 'stuck', 'blocked_reported', 'approaching'):
        assert table['all'][key] == sum(table[label][key] for label in CLASSES)
    with open(os.path.join(out, 'table.md'), encoding='utf-8') as stream:
        markdown = stream.read()
    for label in CLASSES + ('all',):
        assert f'| {label} | {table[label]["scenes"]} | {table[label]["success"]} |' in markdown


def test_campaign_avoidable_scenes_touch_nothing(campaign) -> None:
    # Every kind of sim ground-truth contact: obstacles, environment (pedestal, floor), self.
    _, outcome = campaign
    avoidable = [row for row in outcome['results'] if row['avoidable']]
    assert len(avoidable) >= CAMPAIGN_SCENES // 2
    touched = {row['name']: row['summary']['contacts_by_pair'] for row in avoidable
               if row['contact_steps'] > 0 or row['summary']['contacts_by_pair']}
    assert not touched
    for row in avoidable:
        assert row['summary']['environment_contact_steps'] == 0, row['name']
        assert row['summary']['self_contact_steps'] == 0, row['name']
        assert row['min_clearance_m'] is None or row['min_clearance_m'] >= 0.0, row['name']


def test_worst_scene_file_reruns_to_the_same_summary(campaign) -> None:
    out, outcome = campaign
    rows = outcome['results']
    assert outcome['worst'] == [os.path.join(out, f'worst_{k}.yaml') for k in (1, 2, 3)]
    least = min(rows, key=lambda row: row['min_clearance_m'])
    scenario = Scenario.load(outcome['worst'][0])
    assert scenario.name == least['name']
    # Isolated as the sweep's runs are: another test's graph in this ROS domain would add its
    # commands to the count (seen: 524 instead of 398).
    with isolated_ros():
        summary = run(scenario, out_dir=None, record=False)
    recorded = least['summary']
    assert summary['command_count'] == pytest.approx(recorded['command_count'], abs=2)
    # Lockstep is not bit-exact on a loaded machine (when no command comes for lockstep_kick,
    # 0.5 s of wall time, the sim bridge publishes its state again): 219 contact steps against
    # 222 were seen. The same scene must still come out the same to a centimetre or two.
    assert (summary['contact_steps'] > 0) == (recorded['contact_steps'] > 0)
    assert summary['contact_steps'] == pytest.approx(recorded['contact_steps'], rel=0.1, abs=3)
    assert summary['min_clearance_m'] == pytest.approx(recorded['min_clearance_m'], abs=0.01)
    assert summary['goal_error_m'] == pytest.approx(recorded['goal_error_m'], abs=0.02)


def _ray_head_ready(log_path: str, process: subprocess.Popen, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        with open(log_path, encoding='utf-8', errors='replace') as stream:
            if 'Ray runtime started' in stream.read():
                return True
        time.sleep(0.5)
    return False


@pytest.fixture
def ray_head(monkeypatch):
    """Start a Ray head of this test's own on 127.0.0.1 with its own token; yield its address."""
    if importlib.util.find_spec('ray') is None:
        pytest.skip('ray is not installed (pip install -r requirements-ray.txt)')
    # Ray turns 127.0.0.1 into the machine's outward address unless clusters are "disabled"
    # (its single-machine mode); token authentication is on by default since Ray 2.61.
    environment = {'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER': '0', 'RAY_AUTH_MODE': 'token',
                   'RAY_AUTH_TOKEN': secrets.token_hex(16), 'RAY_USAGE_STATS_ENABLED': '0'}
    for name, value in environment.items():
        monkeypatch.setenv(name, value)
    temp = tempfile.mkdtemp(prefix='ray')  # short: Ray's socket paths must fit 107 bytes
    port = _free_port()
    log_path = os.path.join(temp, 'head.log')
    ray = os.path.join(os.path.dirname(sys.executable), 'ray')
    with open(log_path, 'w', encoding='utf-8') as log:
        process = subprocess.Popen(
            [ray, 'start', '--head', '--node-ip-address=127.0.0.1', f'--port={port}',
             '--num-cpus=2', '--include-dashboard=false', '--disable-usage-stats',
             f'--temp-dir={temp}', '--block'],
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        if not _ray_head_ready(log_path, process, 180.0):
            with open(log_path, encoding='utf-8', errors='replace') as stream:
                pytest.fail(f'the Ray head did not start:\n{stream.read()[-3000:]}')
        yield f'127.0.0.1:{port}'
    finally:
        _stop_group(process)
        shutil.rmtree(temp, ignore_errors=True)


def _stop_group(process: subprocess.Popen) -> None:
    """Stop the Ray head and everything it started (its own process group)."""
    for sig, grace in ((signal.SIGTERM, 15.0), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
        if sig == signal.SIGKILL:
            return
    # The head has exited; whatever it started in its group goes too.
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _free_port() -> int:
    """Return a TCP port free on 127.0.0.1 now (released again for the head to take)."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def test_ray_cluster_runs_the_same_scenes(ray_head, campaign, tmp_path) -> None:
    _, local = campaign
    outcome = sweep(2, SEED, str(tmp_path), ray_address=ray_head,
                    duration=CAMPAIGN_DURATION, worst_count=1)
    assert outcome['meta']['runner'] == f'ray {ray_head}'
    for row in outcome['results']:
        twin = local['results'][row['index']]
        assert row['name'] == twin['name'] and row['label'] == twin['label']
        # The same scene, so the same outcome to a centimetre or two (5.4 mm apart seen at the
        # end of a 4 s run with the arm still moving; see the worst-scene rerun).
        assert row['start_clearance_m'] == twin['start_clearance_m']
        assert row['summary']['command_count'] == pytest.approx(
            twin['summary']['command_count'], abs=2)
        assert row['goal_error_m'] == pytest.approx(twin['goal_error_m'], abs=0.02)
        assert row['min_clearance_m'] == pytest.approx(twin['min_clearance_m'], abs=0.01)
        assert math.isfinite(row['wall_time_s'])
    assert os.path.exists(os.path.join(tmp_path, 'table.md'))


def test_a_scene_that_fails_is_reported_not_lost(tmp_path) -> None:
    outcome = sweep(1, SEED, str(tmp_path), jobs=1, stack='no_such_stack', duration=2.0)
    (error,) = outcome['errors']
    assert error['index'] == 0 and 'no_such_stack' in error['error']
    assert outcome['results'] == [] and outcome['table']['all']['scenes'] == 0
    with open(os.path.join(tmp_path, 'table.md'), encoding='utf-8') as stream:
        assert '1 scene(s) did not run' in stream.read()


def _spin_until(executor, condition, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert condition()


def test_run_monitor_keeps_the_last_status_and_counts_blocked_reports() -> None:
    """The run summary's ``status_message``, ``status_level``, ``blocked``, ``blocked_ticks``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from hqp_dmp.run import RunMonitor
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    def status(level: bytes, message: str, blocked_by: str = '') -> DiagnosticArray:
        values = [KeyValue(key='watchdog', value='ok')]
        if blocked_by:
            values.append(KeyValue(key='blocked_by', value=blocked_by))
        return DiagnosticArray(status=[DiagnosticStatus(level=level, name='hqp_controller',
                                                        message=message, values=values)])

    with isolated_ros():
        context = Context()
        rclpy.init(args=[], context=context)
        listener = Node('monitor', context=context)
        talker = Node('controller_status', context=context)
        executor = SingleThreadedExecutor(context=context)
        try:
            monitor = RunMonitor()
            monitor.attach(listener, ['j'] * 6, np.ones(6))
            publisher = talker.create_publisher(DiagnosticArray, '/hqp/status', 10)
            executor.add_node(listener)
            executor.add_node(talker)
            _spin_until(executor, lambda: publisher.get_subscription_count() > 0)
            # The message, or a blocked_by value alone, says blocked.
            sent = [(status(DiagnosticStatus.OK, 'tracking /dmp/target'), False),
                    (status(DiagnosticStatus.WARN, 'blocked by obstacle scenario/2',
                            'scenario/2'), True),
                    (status(DiagnosticStatus.WARN, 'tracking', 'scenario/1'), True),
                    (status(DiagnosticStatus.OK, 'tracking /dmp/target'), False)]
            for message, blocked in sent:
                before = monitor.status
                publisher.publish(message)
                _spin_until(executor, lambda: monitor.status is not before)
                assert monitor.blocked == blocked
                assert monitor.status_level == ord(message.status[0].level)
                assert monitor.status_message == message.status[0].message
            assert monitor.blocked_ticks == 2
        finally:
            executor.shutdown()
            listener.destroy_node()
            talker.destroy_node()
            rclpy.try_shutdown(context=context)
