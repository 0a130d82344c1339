"""Report metrics on synthetic recordings whose answers are known in closed form."""

import json
import math
import os

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import PoseStamped
from geometry_msgs.msg import Transform
from hqp_controller.robot_description import load
from hqp_dmp import recorded_run, report, run_metrics, run_plots
from hqp_dmp_ros.mcap_writer import RosMcapWriter
from hqp_dmp_ros.recorder import GRAPH_TOPICS
from matplotlib.image import imread
import numpy as np
import pinocchio as pin
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_msgs.msg import String
from std_msgs.msg import UInt32
from trajectory_msgs.msg import MultiDOFJointTrajectory
from trajectory_msgs.msg import MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

SIM_START = 1000.0  # s of sim time at the first sample
WALL_START = 1.7e9  # s of wall time at the first sample
RTF = 2.5
OMEGA = 2 * math.pi
AMPLITUDES = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
OFFSETS = np.array([0.0, -1.0, 1.2, 0.3, -0.2, 0.1])
EE_OFFSET = np.array([0.003, 0.0, 0.004])
GOAL = np.array([0.72, -0.2, 0.41])
DURATION = 2.0


def _time(t: float) -> Time:
    total = int(round((SIM_START + t) * 1e9))
    return Time(sec=total // 10 ** 9, nanosec=total % 10 ** 9)


def _target(t: float) -> np.ndarray:
    return np.array([0.5 + 0.1 * t, -0.2, 0.3 + 0.05 * t])


def _joint_state(t: float, with_velocity: bool) -> JointState:
    msg = JointState(name=list(reversed(recorded_run.UR10_JOINTS)))  # read by name, not index
    msg.header.stamp = _time(t)
    msg.position = list(reversed(AMPLITUDES * np.sin(OMEGA * t) + OFFSETS))
    if with_velocity:
        msg.velocity = list(reversed(AMPLITUDES * OMEGA * np.cos(OMEGA * t)))
    return msg


def _status(k: int, with_total: bool) -> DiagnosticArray:
    values = [KeyValue(key='solve_time_us', value=str(k + 1) if k <= 100 else 'n/a'),
              KeyValue(key='iterations', value=str(k % 7))]
    if with_total:
        values.append(KeyValue(key='safe_exits_total', value=str(sum(k >= s for s in (20, 50,
                                                                                      80)))))
    else:
        values.append(KeyValue(key='safe_exit', value='true' if k in (3, 4, 40, 90) else 'false'))
    return DiagnosticArray(status=[DiagnosticStatus(name='hqp', values=values)])


def _marker(marker_id: int, x: float, action: int = Marker.ADD) -> MarkerArray:
    marker = Marker(ns='obstacles', id=marker_id, type=Marker.SPHERE, action=action)
    marker.header.frame_id = 'base_link'
    marker.pose.position.x, marker.pose.position.z, marker.pose.orientation.w = x, 0.4, 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = 0.2
    return MarkerArray(markers=[marker])


def synthetic_messages(with_velocity: bool = True, with_total: bool = True) -> list:
    """Return ``(t, topic, message)`` of a 2 s run."""
    messages = [(-5.0, '/robot_description', String(data='<robot name="ur10"/>'))]
    for k in range(int(DURATION / 0.002) + 1):
        messages.append((k * 0.002, '/joint_states', _joint_state(k * 0.002, with_velocity)))
    for k in range(int(DURATION / 0.01) + 1):
        t = k * 0.01
        target = MultiDOFJointTrajectory(points=[MultiDOFJointTrajectoryPoint(
            transforms=[Transform()])])
        translation = target.points[0].transforms[0].translation
        translation.x, translation.y, translation.z = _target(t)
        messages.append((t, '/dmp/target', target))
        pose = PoseStamped()
        ee_t = t + 0.005
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
            _target(ee_t) + EE_OFFSET)
        messages.append((ee_t, '/hqp/end_effector', pose))
        messages.append((t, '/sim/clearance', Float64(data=0.3 - 0.2 * math.sin(math.pi * t / 2))))
        messages.append((t, '/sim/contacts', UInt32(data=2 if 1.0 <= t <= 1.05 else 0)))
        messages.append((t, '/hqp/status', _status(k, with_total)))
    for t, point in ((0.1, (9.0, 9.0, 9.0)), (1.5, GOAL)):
        goal = PointStamped()
        goal.point.x, goal.point.y, goal.point.z = point
        messages.append((t, '/goal', goal))
    messages += [(0.2, '/obstacles', _marker(1, 0.6)), (0.3, '/obstacles', _marker(2, 0.9)),
                 (0.4, '/obstacles', _marker(1, 0.6, Marker.DELETE))]
    return messages


def write_bag(path: str, messages: list) -> str:
    writer = RosMcapWriter(path, chunk_size=4096)
    channels = {}
    for t, topic, msg in sorted(messages, key=lambda m: m[0]):
        if topic not in channels:
            channels[topic] = writer.add_channel(topic, GRAPH_TOPICS[topic])
        log_time = int(round((SIM_START + t) * 1e9))
        publish = (WALL_START - 3600.0 if topic == '/robot_description'
                   else WALL_START + t / RTF)
        writer.write(channels[topic], serialize_message(msg), log_time, int(round(publish * 1e9)))
    writer.close()
    return path


@pytest.fixture(scope='module')
def synthetic(tmp_path_factory):
    return write_bag(str(tmp_path_factory.mktemp('report') / 'synthetic.mcap'),
                     synthetic_messages())


def test_metrics_have_their_known_values(synthetic):
    metrics = run_metrics.compute_metrics(synthetic)
    limits = np.array(run_metrics.VELOCITY_LIMITS)
    assert metrics['max_velocity_ratio'] == pytest.approx(AMPLITUDES * OMEGA / limits, rel=1e-9)
    assert metrics['max_acceleration_ratio'] == pytest.approx(
        AMPLITUDES * OMEGA ** 2 / run_metrics.ACCELERATION_LIMIT, rel=1e-3)
    assert metrics['jerk_rms'] == pytest.approx(AMPLITUDES * OMEGA ** 3 / math.sqrt(2), rel=1e-2)
    assert metrics['jerk_rms_overall'] == pytest.approx(
        math.sqrt(np.mean((AMPLITUDES * OMEGA ** 3) ** 2) / 2), rel=1e-2)
    assert metrics['tracking_rms_m'] == pytest.approx(np.linalg.norm(EE_OFFSET), rel=1e-9)
    # The last end-effector sample (t = 2.005 s) lies past the last target (t = 2 s).
    assert metrics['tracking_samples'] == int(DURATION / 0.01)
    # The goal error's tool0 is the last joint state's (t = 2 s: q = OFFSETS), not the feedback.
    model = pin.buildModelFromUrdf(load().urdf_path)
    data = model.createData()
    pin.framesForwardKinematics(model, data, OFFSETS)
    final_tool0 = data.oMf[model.getFrameId('tool0')].translation
    assert metrics['goal_error_m'] == pytest.approx(np.linalg.norm(final_tool0 - GOAL), rel=1e-9)
    assert metrics['min_clearance_m'] == pytest.approx(0.1, abs=1e-12)
    assert metrics['min_clearance_time_s'] == pytest.approx(1.0, abs=1e-9)
    assert metrics['contacts_max'] == 2
    assert metrics['contact_samples'] == 6
    assert metrics['solve_time_us_p50'] == pytest.approx(51.0)
    assert metrics['solve_time_us_p99'] == pytest.approx(100.0)
    assert metrics['solve_time_us_max'] == pytest.approx(101.0)
    assert metrics['iterations_max'] == 6.0
    assert metrics['safe_exits'] == 3
    assert metrics['real_time_factor'] == pytest.approx(RTF, rel=1e-6)
    assert metrics['obstacles'] == 1
    assert metrics['messages']['/joint_states'] == int(DURATION / 0.002) + 1
    json.dumps(metrics, allow_nan=False)


def test_positions_only_and_safe_exit_flags(tmp_path):
    path = write_bag(str(tmp_path / 'no_velocity.mcap'),
                     synthetic_messages(with_velocity=False, with_total=False))
    metrics = run_metrics.compute_metrics(path, accel_limit=10.0)
    limits = np.array(run_metrics.VELOCITY_LIMITS)
    assert metrics['max_velocity_ratio'] == pytest.approx(AMPLITUDES * OMEGA / limits, rel=1e-4)
    assert metrics['max_acceleration_ratio'] == pytest.approx(
        AMPLITUDES * OMEGA ** 2 / 10.0, rel=1e-3)
    assert metrics['safe_exits'] == 4


def test_missing_topics_give_none_and_no_plots(tmp_path):
    path = write_bag(str(tmp_path / 'clearance_only.mcap'),
                     [(0.01 * k, '/sim/clearance', Float64(data=1.0 + k)) for k in range(5)])
    metrics = run_metrics.compute_metrics(path)
    assert metrics['min_clearance_m'] == 1.0
    for key in ('goal_error_m', 'tracking_rms_m', 'max_velocity_ratio', 'solve_time_us_p50',
                'safe_exits', 'contacts_max'):
        assert metrics[key] is None, key
    written = run_plots.make_plots(path, str(tmp_path / 'plots'))
    assert [os.path.basename(p) for p in written] == ['clearance.png']
    with pytest.raises(ValueError):
        run_metrics.compute_metrics(path, accel_limit=0.0)


def test_plots_and_cli(synthetic, tmp_path, capsys):
    out = str(tmp_path / 'out')
    assert report.main([synthetic, '--out', out, '--json']) == 0
    printed = json.loads(capsys.readouterr().out)
    assert sorted(os.path.basename(p) for p in printed.pop('plots')) == [
        'clearance.png', 'end_effector_path.png', 'joint_velocities.png', 'tracking_error.png']
    assert printed == json.loads(json.dumps(run_metrics.compute_metrics(synthetic)))
    for name in os.listdir(out):
        image = imread(os.path.join(out, name))
        assert image.shape[0] > 200 and image.shape[1] > 200
        assert image[..., :3].std() > 0.01  # something is drawn
    assert report.main([synthetic, '--no-plots']) == 0
    assert 'real_time_factor' in capsys.readouterr().out
    assert report.main([str(tmp_path / 'missing.mcap')]) == 2
    assert 'no recording' in capsys.readouterr().err
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording\n')
    assert report.main([str(text)]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err


def test_status_keys_as_the_controller_publishes_them():
    run = recorded_run.Run(path='status_only.mcap', status=[
        {'solve_time_us': '12.5', 'safe_exit': '', 'safe_exit_count': '0', 'iterations': '4'},
        {'solve_time_us': 'nan', 'safe_exit': 'predict', 'safe_exit_count': '1'},
        {'solve_time_ms': '0.02', 'safe_exit': 'zero', 'safe_exit_count': '3',
         'iterations': 'many'},
    ])
    metrics = run_metrics.compute_metrics(run)
    assert metrics['safe_exits'] == 3
    assert metrics['solve_time_us_p50'] == pytest.approx(16.25)
    assert metrics['solve_time_us_max'] == pytest.approx(20.0)
    assert metrics['iterations_max'] == 4.0
    assert metrics['status_keys'] == ['iterations', 'safe_exit', 'safe_exit_count',
                                      'solve_time_ms', 'solve_time_us']
    values = ('', 'False', 'predict', '1', 'none', 'True')
    flags = recorded_run.Run(path='flags.mcap', status=[{'safe_exit': v} for v in values])
    assert run_metrics.compute_metrics(flags)['safe_exits'] == 3


def test_repeated_joint_time_stamps_are_dropped():
    run = recorded_run.Run(path='', joint_t=np.array([0.0, 0.01, 0.01, 0.02, 0.015, 0.03]),
                           q=np.arange(36.0).reshape(6, 6), qd=np.ones((6, 6)))
    assert recorded_run.drop_repeated_joint_samples(run) == 2
    np.testing.assert_array_equal(run.joint_t, [0.0, 0.01, 0.02, 0.03])
    np.testing.assert_array_equal(run.q[:, 0], [0.0, 6.0, 18.0, 30.0])
    assert run.qd.shape == (4, 6)


def test_plot_title_and_tracking_error_series(synthetic):
    run = recorded_run.load_run(synthetic)
    assert run_plots.plot_title(run) == 'synthetic \u2014 synthetic.mcap'
    t, errors = run_metrics.tracking_errors(run)
    assert len(t) == run_metrics.compute_metrics(run)['tracking_samples']
    assert np.sqrt(np.mean(errors ** 2)) == pytest.approx(np.linalg.norm(EE_OFFSET), rel=1e-9)
