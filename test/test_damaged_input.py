"""``report`` and ``replay`` on incomplete recordings: a file cut at 60 %, a killed recorder."""

import io
import json
import os
import re
import signal
import subprocess
import sys

from dmp_generator import mcap_reader
from graph_samples import SpinningContext
from graph_samples import wait_for
from hqp_dmp import run_metrics
from mcap.reader import make_reader
import pytest
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64
from test_report import SIM_START
from test_report import synthetic_messages
from test_report import write_bag

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WARNING = re.compile(r'recording ends at t = (\d+\.\d{3}) s \(no footer: killed\?\); '
                     r'`mcap recover` can rebuild its index')


def _cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'hqp_dmp.cli', *args], cwd=ROOT,
                          env=dict(os.environ), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def cut(tmp_path_factory):
    """Write a synthetic run and a copy cut at 60 % of its bytes; return the expected span."""
    folder = tmp_path_factory.mktemp('damaged')
    whole = write_bag(str(folder / 'whole.mcap'), synthetic_messages())
    with open(whole, 'rb') as stream:
        data = stream.read()
    size = int(0.6 * len(data))
    summary = make_reader(io.BytesIO(data)).get_summary()
    # What must survive, from the complete file's own index: the chunks wholly before the cut.
    kept = [c for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= size]
    assert 0 < len(kept) < len(summary.chunk_indexes)
    path = str(folder / 'cut.mcap')
    with open(path, 'wb') as stream:
        stream.write(data[:size])
    start = min(c.message_start_time for c in summary.chunk_indexes)
    end = max(c.message_end_time for c in kept)
    return path, start, end, summary.statistics.message_end_time


def test_every_cut_of_a_complete_file_reads_without_error(tmp_path):
    """Cut at any byte, a file is an incomplete recording: its tail may parse as a footer."""
    whole = write_bag(str(tmp_path / 'whole.mcap'), synthetic_messages()[:60])
    with open(whole, 'rb') as stream:
        data = stream.read()
    summary = make_reader(io.BytesIO(data)).get_summary()
    ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    path = str(tmp_path / 'cut.mcap')
    # Reading back is quadratic in the cuts: every byte for the footer, a sample for the rest.
    sampled = set(range(0, len(data), 13)) | {e + d for e in ends for d in (-1, 0)}
    readable = {}
    for size in range(len(data)):
        with open(path, 'wb') as stream:
            stream.write(data[:size])
        assert not mcap_reader.has_summary(path), size
        if size in sampled:
            readable[size] = sum(1 for _ in mcap_reader.iter_messages(path,
                                                                      log_time_order=False))
    counts = [readable[size] for size in sorted(readable)]
    assert counts == sorted(counts)
    assert counts[-1] == summary.statistics.message_count
    assert readable[ends[0] - 1] == 0 < readable[ends[0]]
    assert mcap_reader.has_summary(whole)


def test_report_of_a_cut_file_warns_and_says_incomplete(cut):
    path, start, end, full_end = cut
    result = _cli('report', path, '--json', '--no-plots')
    assert result.returncode == 0, result.stderr
    match = WARNING.search(result.stderr)
    assert match, result.stderr
    assert float(match.group(1)) == pytest.approx((end - start) * 1e-9, abs=1e-3)
    metrics = json.loads(result.stdout)
    assert metrics['complete'] is False
    assert metrics['covered_log_time_ns'] == [start, end]
    assert end < full_end
    assert metrics['covered_s'] == pytest.approx((end - start) * 1e-9)
    assert metrics['duration_s'] < (full_end - start) * 1e-9


def test_report_of_a_complete_file_does_not_warn(cut, tmp_path):
    whole = os.path.join(os.path.dirname(cut[0]), 'whole.mcap')
    metrics = run_metrics.compute_metrics(whole)
    assert metrics['complete'] is True
    assert metrics['covered_log_time_ns'][0] == int(round((SIM_START - 5.0) * 1e9))
    result = _cli('report', whole, '--no-plots')
    assert result.returncode == 0 and 'WARN' not in result.stderr


def test_replay_of_a_cut_file_warns_and_counts(cut):
    path = cut[0]
    readable = sum(1 for _ in mcap_reader.iter_messages(path, log_time_order=False))
    result = _cli('replay', path, '--rate', '50')
    assert result.returncode == 0, result.stderr
    assert WARNING.search(result.stderr), result.stderr
    assert f'replayed {readable} messages' in result.stdout


def test_killed_recorder(tmp_path):
    path = str(tmp_path / 'killed.mcap')
    process = subprocess.Popen(
        [sys.executable, '-m', 'hqp_dmp.cli', 'record', '-o', path, '--topics',
         '/sim/clearance', '--flush-period', '0.05'],
        cwd=ROOT, env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    ros = SpinningContext()
    try:
        publisher = ros.node('feed').create_publisher(Float64, '/sim/clearance',
                                                      QoSProfile(depth=100))
        assert wait_for(lambda: publisher.get_subscription_count() > 0, timeout=30.0)
        for k in range(25):
            publisher.publish(Float64(data=float(k)))
        assert wait_for(lambda: os.path.getsize(path) > 64 and sum(
            1 for _ in mcap_reader.iter_messages(path, log_time_order=False)) == 25, timeout=30)
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=20)
    finally:
        process.kill()
        ros.shutdown()
    assert not mcap_reader.has_summary(path)
    result = _cli('report', path, '--json', '--no-plots')
    assert result.returncode == 0, result.stderr
    assert WARNING.search(result.stderr), result.stderr
    metrics = json.loads(result.stdout)
    assert metrics['complete'] is False
    assert metrics['messages'] == {'/sim/clearance': 25}
    first, last = metrics['covered_log_time_ns']
    assert metrics['covered_s'] == pytest.approx((last - first) * 1e-9)
    replayed = _cli('replay', path, '--rate', '10')
    assert replayed.returncode == 0, replayed.stderr
    assert WARNING.search(replayed.stderr), replayed.stderr
    assert 'replayed 25 messages' in replayed.stdout
