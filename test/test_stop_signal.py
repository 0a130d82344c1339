"""SIGINT and SIGTERM stop ``run``, ``record`` and ``replay`` cleanly: real subprocesses."""

import glob
import json
import os
import signal
import subprocess
import sys

from dmp_generator import mcap_reader
from graph_samples import SpinningContext
from graph_samples import wait_for
from hqp_dmp_ros.mcap_writer import RosMcapWriter
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
from std_msgs.msg import UInt32

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIGNALS = [signal.SIGINT, signal.SIGTERM]


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'hqp_dmp.cli', *args], cwd=ROOT,
                            env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _messages(path: str, topic: str) -> int:
    """Messages readable so far in a file being written (0 while it has no complete chunk)."""
    if not os.path.isfile(path) or os.path.getsize(path) < 64:
        return 0
    return sum(1 for _ in mcap_reader.iter_messages(path, [topic], log_time_order=False))


def _stop(process: subprocess.Popen, signum: int) -> tuple[str, str]:
    process.send_signal(signum)
    try:
        return process.communicate(timeout=60)
    finally:
        process.kill()


def _assert_clean_stop(process: subprocess.Popen, err: str, signum: int, program: str) -> None:
    assert process.returncode == 0, err
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if 'received, stopping' in line]
    assert lines == [f'{program}: {signum.name} received, stopping and finishing the files']


@pytest.mark.parametrize('signum', SIGNALS)
def test_run_finishes_recording_and_summary(tmp_path, signum):
    out = tmp_path / 'run'
    process = _start('run', 'avoid_vortex', '--out', str(out), '--duration', '300')
    try:
        assert wait_for(lambda: any(_messages(p, '/joint_states') > 0 for p in
                                    glob.glob(str(out / '**' / '*.mcap'), recursive=True)),
                        timeout=120.0), 'the run never recorded a joint state'
    except AssertionError:
        process.kill()
        raise
    stdout, err = _stop(process, signum)
    _assert_clean_stop(process, err, signum, 'hqp-dmp run')
    assert 'STOPPED by a signal' in stdout
    with open(out / 'summary.json', encoding='utf-8') as stream:
        summary = json.load(stream)
    assert summary['stopped'] is True
    assert 0.0 < summary['sim_time_s'] < 300.0
    recording = summary['recording']
    assert mcap_reader.has_summary(recording)
    assert _messages(recording, '/joint_states') > 0


def _feed(process: subprocess.Popen, ros: SpinningContext, path: str) -> int:
    node = ros.node(f'feed_{process.pid}')
    publisher = node.create_publisher(Float64, '/sim/clearance', QoSProfile(depth=100))
    assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=30.0)
    for k in range(25):
        publisher.publish(Float64(data=float(k)))
    assert wait_for(lambda: _messages(path, '/sim/clearance') == 25, timeout=30.0)
    return 25


@pytest.mark.parametrize('signum', SIGNALS)
def test_record_finishes_the_file(tmp_path, signum):
    path = str(tmp_path / 'rec.mcap')
    process = _start('record', '-o', path, '--topics', '/sim/clearance',
                     '--flush-period', '0.05')
    ros = SpinningContext()
    try:
        sent = _feed(process, ros, path)
        stdout, err = _stop(process, signum)
    finally:
        process.kill()
        ros.shutdown()
    _assert_clean_stop(process, err, signum, 'hqp-dmp record')
    assert f'recorded {sent} messages' in stdout
    assert mcap_reader.has_summary(path)


@pytest.fixture
def long_recording(tmp_path):
    """200 ``/sim/contacts`` messages 50 ms apart: ten seconds of playback."""
    path = str(tmp_path / 'long.mcap')
    writer = RosMcapWriter(path)
    channel = writer.add_channel('/sim/contacts', 'std_msgs/msg/UInt32', [QoSProfile(depth=10)])
    for k in range(200):
        writer.write(channel, serialize_message(UInt32(data=k)), k * 50_000_000, k)
    writer.close()
    return path


@pytest.mark.parametrize('signum', SIGNALS)
def test_replay_counts_what_it_sent(long_recording, signum):
    ros = SpinningContext()
    received = []
    try:
        node = ros.node('replay_listener')
        node.create_subscription(UInt32, '/sim/contacts', lambda m: received.append(m.data),
                                 QoSProfile(depth=1000))
        process = _start('replay', long_recording, '--wait-for-subscribers', '30')
        try:
            assert wait_for(lambda: len(received) >= 10, timeout=60.0)
        except AssertionError:
            process.kill()
            raise
        stdout, err = _stop(process, signum)
        _assert_clean_stop(process, err, signum, 'hqp-dmp replay')
        count = int(stdout.split('replayed ')[1].split()[0])
        assert wait_for(lambda: len(received) == count, timeout=30.0)
    finally:
        ros.shutdown()
    assert 10 <= count < 200
    assert received == list(range(count))
