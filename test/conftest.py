"""Test-wide isolation: a ROS domain of its own per test process, localhost discovery."""

import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

# Many test processes may run on this machine at once (other sessions, CI): a domain id derived
# from the pid keeps their DDS traffic apart. Valid ids for Fast DDS on localhost are 0..101.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('MPLBACKEND', 'Agg')
# Tiny matrices: a threaded OpenBLAS costs more waking its pool than it computes (see Makefile).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

# Our own sources only: the linters must not walk into .venv.
LINTED_PATHS = [
    os.path.join(ROOT, name)
    for name in ('hqp_controller', 'dmp_generator', 'ur10_sim_bridge', 'hqp_dmp_ros', 'hqp_dmp',
                 'launch', 'test', 'bench', 'setup.py')
    if os.path.exists(os.path.join(ROOT, name))
]


@pytest.fixture
def graph() -> object:
    """Yield a ``ros_graph.RosGraph`` (nodes in a context of their own), then close it."""
    from ros_graph import RosGraph
    built = RosGraph()
    yield built
    built.close()
