"""Demonstrations: minimum jerk (Eq. 5.16), the ellipsoid arc (Eq. 5.17), CSV and MCAP files."""

import math
import os
import sys

from dmp_generator.demos import Demonstration, ellipsoid_arc, load_csv, load_mcap, \
    minimum_jerk, TABLE_5_2, TABLE_6_1
from dmp_generator.dmp import DmpParameters
from dmp_generator.learning import learn
from mcap_ros2.writer import Writer
import numpy as np
import pytest

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _message_definition(datatype: str) -> str:
    """Compose a ROS 2 message definition with its dependencies from the installed .msg files."""
    share = os.path.join(os.environ.get('AMENT_PREFIX_PATH', sys.prefix).split(os.pathsep)[0],
                         'share')
    order, pending, texts = [], [datatype], {}
    while pending:
        name = pending.pop(0)
        if name in texts:
            continue
        package, message = name.split('/')
        with open(os.path.join(share, package, 'msg', message + '.msg')) as stream:
            texts[name] = stream.read()
        order.append(name)
        for line in texts[name].splitlines():
            fields = line.split('#')[0].split()
            if len(fields) < 2 or '=' in fields[1]:
                continue
            field_type = fields[0].split('[')[0]
            if field_type in PRIMITIVES or field_type.startswith('string<'):
                continue
            pending.append(field_type if '/' in field_type else f'{package}/{field_type}')
    parts = [texts[order[0]]]
    for name in order[1:]:
        parts.append('=' * 80 + f'\nMSG: {name}\n' + texts[name])
    return '\n'.join(parts)


def _header(t: float) -> dict:
    sec = int(math.floor(t))
    return {'stamp': {'sec': sec, 'nanosec': int(round((t - sec) * 1e9))}, 'frame_id': 'base'}


def _write_mcap(path: str, demo: Demonstration, t0: float = 100.0,
                stamped: bool = True) -> None:
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        pose = writer.register_msgdef('geometry_msgs/msg/PoseStamped',
                                      _message_definition('geometry_msgs/PoseStamped'))
        point = writer.register_msgdef('geometry_msgs/msg/PointStamped',
                                       _message_definition('geometry_msgs/PointStamped'))
        text = writer.register_msgdef('std_msgs/msg/String',
                                      _message_definition('std_msgs/String'))
        for t, (x, y, z) in zip(demo.times, demo.positions):
            stamp = t0 + t if stamped else 0.0
            log_time = int(round((t0 + t) * 1e9))
            writer.write_message('/hqp/end_effector', pose, {
                'header': _header(stamp),
                'pose': {'position': {'x': x, 'y': y, 'z': z},
                         'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}},
                log_time=log_time, publish_time=log_time)
            writer.write_message('/goal', point, {
                'header': _header(stamp), 'point': {'x': -x, 'y': -y, 'z': -z}},
                log_time=log_time, publish_time=log_time)
            writer.write_message('/chatter', text, {'data': 'hello'}, log_time=log_time,
                                 publish_time=log_time)
        writer.finish()


def test_minimum_jerk_follows_eq_5_16():
    demo = minimum_jerk(0.0, 2.0, 10.0)
    assert demo.times[-1] == pytest.approx(10.0)
    assert demo.positions[0, 0] == 0.0 and demo.positions[-1, 0] == pytest.approx(2.0)
    assert demo.positions[500, 0] == pytest.approx(1.0)
    velocity, acceleration = demo.derivatives()
    assert abs(velocity[0, 0]) < 1e-5 and abs(velocity[-1, 0]) < 1e-5
    assert velocity[500, 0] == pytest.approx(15.0 / 8.0 * 2.0 / 10.0, rel=1e-4)
    assert np.all(np.diff(demo.positions[:, 0]) >= 0.0)
    np.testing.assert_allclose(acceleration[:, 0], -acceleration[::-1, 0], atol=1e-4)


def test_ellipsoid_arc_follows_eq_5_17_with_table_5_2():
    demo = ellipsoid_arc()
    x0, y0, z0 = TABLE_5_2['start']
    np.testing.assert_allclose(demo.start, TABLE_5_2['start'])
    np.testing.assert_allclose(demo.end, [x0 - 2.0, y0, z0 + 0.4 * math.pi], atol=1e-12)
    ellipse = ((demo.positions[:, 0] - x0 + 1.0) / 1.0) ** 2 + \
        ((demo.positions[:, 1] - y0) / 0.5) ** 2
    np.testing.assert_allclose(ellipse, 1.0)
    np.testing.assert_allclose(np.diff(demo.positions[:, 2], 2), 0.0, atol=1e-12)


def test_table_6_1_arc():
    demo = ellipsoid_arc(**TABLE_6_1, duration=8.0)
    np.testing.assert_allclose(demo.start, (0.53, 0.57, -0.47))
    np.testing.assert_allclose(demo.end, (0.53 - 1.2, 0.57, -0.47 + 0.3 * math.pi), atol=1e-12)
    assert demo.duration == pytest.approx(8.0)


def test_csv_with_and_without_header(tmp_path):
    demo = ellipsoid_arc(n_samples=101)
    table = np.column_stack((demo.times + 3.0, demo.positions))
    plain = tmp_path / 'plain.csv'
    np.savetxt(plain, table, delimiter=',')
    headed = tmp_path / 'headed.csv'
    np.savetxt(headed, table, delimiter=',', header='t,x,y,z', comments='')
    for path in (plain, headed):
        loaded = load_csv(str(path))
        np.testing.assert_allclose(loaded.times, demo.times, atol=1e-12)
        np.testing.assert_allclose(loaded.positions, demo.positions)


def test_csv_bad_input(tmp_path):
    with pytest.raises(ValueError, match='no such'):
        load_csv(str(tmp_path / 'missing.csv'))
    short = tmp_path / 'short.csv'
    short.write_text('0,1,2,3\n1,1,2\n')
    with pytest.raises(ValueError, match='4 columns'):
        load_csv(str(short))
    words = tmp_path / 'words.csv'
    words.write_text('t,x,y,z\n0,1,2,3\n1,a,2,3\n')
    with pytest.raises(ValueError, match='not numeric'):
        load_csv(str(words))
    backwards = tmp_path / 'backwards.csv'
    backwards.write_text('0,0,0,0\n1,1,1,1\n0.5,2,2,2\n')
    with pytest.raises(ValueError, match='increasing'):
        load_csv(str(backwards))


def test_mcap_pose_and_point_topics(tmp_path):
    demo = ellipsoid_arc(n_samples=201)
    path = str(tmp_path / 'run.mcap')
    _write_mcap(path, demo)
    poses = load_mcap(path, '/hqp/end_effector')
    np.testing.assert_allclose(poses.times, demo.times, atol=1e-8)
    np.testing.assert_allclose(poses.positions, demo.positions)
    points = load_mcap(path, '/goal')
    np.testing.assert_allclose(points.positions, -demo.positions)


def test_mcap_without_stamps_uses_log_time(tmp_path):
    demo = minimum_jerk((0.0, 0.0, 0.0), (0.1, 0.2, 0.3), 2.0, n_samples=51)
    path = str(tmp_path / 'unstamped.mcap')
    _write_mcap(path, demo, stamped=False)
    loaded = load_mcap(path, '/hqp/end_effector')
    np.testing.assert_allclose(loaded.times, demo.times, atol=1e-8)


def test_mcap_bad_input(tmp_path):
    path = str(tmp_path / 'run.mcap')
    _write_mcap(path, ellipsoid_arc(n_samples=11))
    with pytest.raises(ValueError, match='no topic /nope'):
        load_mcap(path, '/nope')
    with pytest.raises(ValueError, match='PoseStamped or'):
        load_mcap(path, '/chatter')
    with pytest.raises(ValueError, match='no such'):
        load_mcap(str(tmp_path / 'missing.mcap'), '/goal')


def test_learning_from_a_recorded_run(tmp_path):
    """A DMP learned from an MCAP recording reproduces the recorded motion."""
    demo = ellipsoid_arc(**TABLE_6_1, duration=10.0, n_samples=1001)
    path = str(tmp_path / 'recorded.mcap')
    _write_mcap(path, demo, t0=1234.5)
    recorded = load_mcap(path, '/hqp/end_effector')
    dmp = learn(recorded, DmpParameters(), fit='trajectory')
    rollout = dmp.rollout(recorded.start, recorded.end, recorded.duration)
    error = np.linalg.norm(rollout.positions - demo.positions, axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 2e-3


def test_demonstration_validation():
    with pytest.raises(ValueError, match='at least 3'):
        Demonstration(np.array([0.0, 1.0]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match='shape'):
        Demonstration(np.arange(4.0), np.zeros((3, 3)))
    with pytest.raises(ValueError, match='finite'):
        Demonstration(np.arange(3.0), np.array([[0.0], [np.nan], [1.0]]))
    with pytest.raises(ValueError, match='duration'):
        minimum_jerk(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match='same'):
        minimum_jerk((0.0, 0.0), (1.0, 1.0, 1.0), 1.0)
    shifted = Demonstration(np.array([5.0, 6.0, 7.0]), np.zeros((3, 2)))
    np.testing.assert_allclose(shifted.times, [0.0, 1.0, 2.0])
