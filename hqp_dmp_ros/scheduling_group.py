"""A scheduling group of its own for the controller executable (Linux autogroup), unprivileged.

With the kernel's autogroup scheduler on (``/proc/sys/kernel/sched_autogroup_enabled``, the
default of desktop and robot-PC distributions), CPU time is shared fairly first between
sessions, then between the threads of one session. A controller started in the session of two
CPU-bound loops (``make test`` beside two busy loops, issue 14) is one thread among them: its
control loop got 15-20 % of a core on this machine, less than its ticks need, and fell seconds
behind (``bench/results/stall.md``). In a session of its own it competes as one group against
the busy session, as a systemd service in a cgroup of its own does, and keeps its deadlines. It
gets no more priority than any other session: no privilege is needed or used.

A new session has no controlling terminal: the terminal's SIGINT (Ctrl-C) and SIGHUP then reach
the controller only through the process that started it (``ros2 launch`` forwards SIGINT). So
that it never outlives that process, the kernel sends it SIGTERM when its parent exits
(``PR_SET_PDEATHSIG``; the controller then ramps the arm to zero and exits, ``spin.py``).
A process that leads its process group (started directly from an interactive shell) cannot
start a session; it keeps the shell's, whose other jobs are all it shares the CPU with.
"""

import ctypes
import os
import signal

#: prctl(2) option: the signal sent to this process when its parent exits.
PR_SET_PDEATHSIG = 1
#: x86_64 system call number of sched_setattr(2) (not wrapped by Python or glibc).
SYS_SCHED_SETATTR = 314


class _SchedAttr(ctypes.Structure):
    """``struct sched_attr`` of sched_setattr(2) (its first version, 56 bytes)."""

    _fields_ = [('size', ctypes.c_uint32), ('sched_policy', ctypes.c_uint32),
                ('sched_flags', ctypes.c_uint64), ('sched_nice', ctypes.c_int32),
                ('sched_priority', ctypes.c_uint32), ('sched_runtime', ctypes.c_uint64),
                ('sched_deadline', ctypes.c_uint64), ('sched_period', ctypes.c_uint64),
                ('util_min', ctypes.c_uint32), ('util_max', ctypes.c_uint32)]


def autogroup_enabled() -> bool:
    """Whether the kernel groups threads by session for scheduling (Linux autogroup)."""
    try:
        with open('/proc/sys/kernel/sched_autogroup_enabled') as flag:
            return flag.read().strip() == '1'
    except OSError:
        return False


def own_session() -> str:
    """Start a session of this process's own, with SIGTERM on the parent's exit.

    Returns:
        What was done, for the log: a new session, or why the process keeps its own.
    """
    if not autogroup_enabled():
        return 'kept the session (no autogroup scheduling in this kernel)'
    parent = os.getppid()
    try:
        os.setsid()
    except OSError as error:
        return f'kept the session ({error.strerror}: this process leads its process group)'
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return ('a session of its own, but no SIGTERM when the parent exits '
                f'({os.strerror(ctypes.get_errno())})')
    if os.getppid() != parent:
        # The parent exited before the request: the signal it would have sent.
        os.kill(os.getpid(), signal.SIGTERM)
    return 'a session (scheduling group) of its own; SIGTERM when the parent exits'


def request_slice(seconds: float) -> str:
    """Ask the EEVDF scheduler (Linux >= 6.12) for a time slice of ``seconds`` for this thread.

    A thread with a shorter slice than the others gets an earlier virtual deadline when it
    wakes up, so it preempts a CPU-bound thread at once instead of waiting for that thread's
    slice to end; its share of the CPU is unchanged. Normal scheduling (SCHED_OTHER) and nice
    are kept: no privilege is needed.

    Args:
        seconds: the slice, s (the kernel clamps it to 0.1-100 ms).

    Returns:
        What was done, for the log.
    """
    if os.uname().machine != 'x86_64':
        return f'no slice request on {os.uname().machine}'
    attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=os.SCHED_OTHER,
                      sched_nice=os.getpriority(os.PRIO_PROCESS, 0),
                      sched_runtime=int(seconds * 1e9))
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(SYS_SCHED_SETATTR, 0, ctypes.byref(attr), 0) != 0:
        return f'time slice not set ({os.strerror(ctypes.get_errno())})'
    return f'time slice {seconds * 1e3:g} ms'
