"""The scheduling group and time slice of the controller executable (``scheduling_group``)."""

import os
import subprocess
import sys

from hqp_dmp_ros.scheduling_group import autogroup_enabled
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CHILD = """
import ctypes, os, signal, sys
sys.path.insert(0, {root!r})
from hqp_dmp_ros.scheduling_group import own_session
before = os.getsid(0)
print(own_session())
libc = ctypes.CDLL(None, use_errno=True)
death = ctypes.c_int(0)
libc.prctl(2, ctypes.byref(death), 0, 0, 0)  # PR_GET_PDEATHSIG
print(before != os.getsid(0), os.getsid(0) == os.getpid(), death.value == signal.SIGTERM)
"""


def _run(code: str, **kwargs) -> list[str]:
    result = subprocess.run([sys.executable, '-c', code.format(root=ROOT)], capture_output=True,
                            text=True, timeout=60, **kwargs)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


@pytest.mark.skipif(not autogroup_enabled(), reason='no autogroup scheduling in this kernel')
def test_a_child_process_gets_a_session_of_its_own_and_sigterm_when_its_parent_exits() -> None:
    said, flags = _run(CHILD)
    assert said.startswith('a session (scheduling group) of its own'), said
    assert flags == 'True True True'


@pytest.mark.skipif(not autogroup_enabled(), reason='no autogroup scheduling in this kernel')
def test_a_process_group_leader_keeps_its_session() -> None:
    # A process started from an interactive shell leads its process group: setsid(2) refuses.
    said, flags = _run(CHILD, process_group=0)
    assert said.startswith('kept the session'), said
    assert flags == 'False False False'


@pytest.mark.skipif(os.uname().machine != 'x86_64', reason='sched_setattr number is x86_64')
def test_the_slice_asked_for_is_the_one_the_kernel_holds_and_normal_scheduling_stays() -> None:
    code = """
import ctypes, os, sys
sys.path.insert(0, {root!r})
from hqp_dmp_ros.scheduling_group import _SchedAttr, request_slice
print(request_slice(0.0003))
attr = _SchedAttr()
libc = ctypes.CDLL(None, use_errno=True)
assert libc.syscall(315, 0, ctypes.byref(attr), ctypes.sizeof(attr), 0) == 0  # sched_getattr
print(attr.sched_runtime, attr.sched_policy == os.SCHED_OTHER, os.sched_getscheduler(0))
"""
    said, held = _run(code)
    if said.startswith('time slice not set'):
        pytest.skip(f'this kernel has no custom slices for normal tasks: {said}')
    assert said == 'time slice 0.3 ms'
    runtime, normal, policy = held.split()
    assert int(runtime) == 300_000 and normal == 'True' and int(policy) == os.SCHED_OTHER
