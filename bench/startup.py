"""Time from process start to the first controller command, with a cold and a warm numba cache.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/startup.py [--repeats 3]
                                                             [--output bench/results/startup.md]
                                                             [--baseline /tmp/base] [--no-numba]

Each sample is a fresh ``python -c`` process that imports the controller (which takes every
kernel of the core from the ahead-of-time module, or compiles or loads it with numba:
``hqp_controller/jit.py``), builds a ``Controller('table_4_4')`` and computes its first command
with two spheres; the time is measured from just before the process is started to the command,
so it includes the interpreter's start and every import. "AOT": the kernels of the module
``make setup`` builds (``python -m hqp_controller.jit``), numba not imported; "warm": numba
(``HQP_DMP_NO_AOT=1``) loading every kernel from its cache; "cold": numba with an empty
``NUMBA_CACHE_DIR`` (every kernel compiled, as on the first run after a change of the sources
without a rebuild). A bare ``python -c pass`` and ``import numpy, pinocchio`` in the same run are
the floor. The node adds rclpy's own start-up (its import and a context, measured here too) to
these. "node": the ``controller`` executable itself (AOT kernels, wall time, default
parameters), timed from just before its process is started to the first command this process
receives on its command topic, while a node of this process publishes the default robot's joint
states (its description's joints, at rest at its initial posture) at 100 Hz (the node commands
once it has two states that agree): issue 17's "controlling within 3 s of start". The cases
are interleaved, ``--repeats`` times (the cold case ``--cold-repeats`` times, as each takes
minutes). ``--baseline TREE`` times the node and AOT cases of another source tree (its own AOT
module; this venv) beside this tree's (which of the two goes first alternates between repeats),
and reports the ratios of the two. ``--no-numba`` leaves the numba cases out.

Robust under load: every sample waits for its process (or, for the node, for the first command:
a condition wait, no fixed sleep) up to ``--timeout`` s (``--cold-timeout`` for a cold cache); a
sample that runs over is reported as timed out rather than ending the run, and the medians are
of the samples that finished.
"""

import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Dict, List, Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.jit import aot_in_use, NO_AOT  # noqa: E402
from hqp_controller.robot_description import load  # noqa: E402
import numpy as np  # noqa: E402
from results_file import command_line, machine_line, positive, publish, report_parser  # noqa: E402

FIRST_COMMAND = """
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
controller = Controller('table_4_4')
q = [0.0, -1.2, 1.5, -1.87, -1.57, 0.0]
spheres = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15), Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15)]
output = controller.step(q, Target((0.8, -0.3, 0.3), (0.0, 0.0, 0.0)), spheres, 0.0)
assert output.command.shape == (6,)
"""
RCLPY = """
import rclpy
rclpy.init()
rclpy.shutdown()
"""
FLOOR = {'python -c pass': 'pass', 'import numpy, pinocchio': 'import numpy, pinocchio'}
COMMAND_TOPIC = '/forward_velocity_controller/commands'


def _environment(cache_dir: str, aot: bool = True, root: str = ROOT) -> Dict[str, str]:
    """Return the environment of a sample: ``cache_dir`` as numba's cache, AOT or numba.

    ``root``: the source tree whose modules the sample imports (first on ``PYTHONPATH``).
    """
    env = {key: value for key, value in os.environ.items()
           if not key.startswith('NUMBA_') and key != NO_AOT}
    env['NUMBA_CACHE_DIR'] = cache_dir
    if not aot:
        env[NO_AOT] = '1'
    env['PYTHONPATH'] = root
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    return env


def _seconds(code: str, cache_dir: str, timeout: float, aot: bool = True,
             root: str = ROOT) -> float:
    """Wall time of a fresh interpreter running ``code``; inf when it runs over ``timeout`` s.

    Raises:
        RuntimeError: the process failed (its stderr's tail in the message).
    """
    started = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, '-c', code], cwd=cache_dir,
                              env=_environment(cache_dir, aot, root), capture_output=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return math.inf
    if done.returncode != 0:
        raise RuntimeError(f'sample failed ({done.returncode}): {done.stderr[-2000:]!r}')
    return time.perf_counter() - started


class CommandProbe:
    """A node of this process: publishes joint states at rest, waits for the first command.

    The joints and the rest posture are those of the node's default robot description
    (``hqp_controller.robot_description.load()``), so the probe follows a change of it.
    """

    def __init__(self) -> None:
        """Start the node and its executor thread (joint states at 100 Hz of wall time)."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self._rclpy = rclpy
        rclpy.init()
        self._node = rclpy.create_node('startup_probe')
        self._publisher = self._node.create_publisher(JointState, '/joint_states', 10)
        # The node's default robot: its joints, at rest at the sim's start.
        description = load()
        self._state = JointState(name=list(description.joint_names),
                                 position=[float(v) for v in description.initial],
                                 velocity=[0.0] * description.dof, effort=[])
        # Best effort matches a command publisher of either reliability.
        self._node.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command,
                                       qos_profile_sensor_data)
        self._node.create_timer(0.01, self._publish)
        self._received = threading.Event()
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _publish(self) -> None:
        self._state.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(self._state)

    def _on_command(self, _msg: object) -> None:
        self._received.set()

    def first_command(self, cache_dir: str, timeout: float, root: str = ROOT) -> float:
        """Seconds from starting the ``controller`` executable to its first command (inf: none).

        The process is stopped (SIGINT, then killed if it lingers) before this returns, and
        commands are awaited only from the process started here.
        """
        executable = os.path.join(os.path.dirname(sys.executable), 'controller')
        self._received.clear()
        started = time.perf_counter()
        process = subprocess.Popen([executable], cwd=cache_dir,
                                   env=_environment(cache_dir, root=root),
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            received = self._received.wait(timeout)
            elapsed = time.perf_counter() - started
            if process.poll() is not None and not received:
                raise RuntimeError(f'the controller exited ({process.returncode}) before a '
                                   'command')
        finally:
            _stop(process)
        # Nothing of this process must reach the next sample.
        self._received.clear()
        return elapsed if received else math.inf

    def close(self) -> None:
        """Stop the executor and the node."""
        self._executor.shutdown()
        self._node.destroy_node()
        self._rclpy.try_shutdown()
        self._thread.join(timeout=10.0)


def _stop(process: subprocess.Popen) -> None:
    """End ``process`` (SIGINT, as ``ros2 run`` is stopped; killed after 30 s)."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def run(repeats: int, cold_repeats: int, timeout: float, cold_timeout: float,
        node: bool = True, baseline: Optional[str] = None,
        numba: bool = True) -> Dict[str, List[float]]:
    """Time every case ``repeats`` times, each cold case with its own empty cache.

    With ``baseline`` (another source tree, with its own current AOT module) its node and AOT
    cases are timed too, beside this tree's, in turn, so that both see the same load. Without
    ``numba`` the numba cases (warm and cold) are left out, and so is the cold compile that
    fills the warm cache (minutes on a loaded machine).
    """
    times: Dict[str, List[float]] = {'node': [], 'aot': [], 'warm': [], 'cold': [],
                                     'rclpy init': []}
    if baseline is not None:
        times.update({'node (baseline)': [], 'aot (baseline)': []})
    times.update({name: [] for name in FLOOR})
    probe: Optional[CommandProbe] = CommandProbe() if node else None
    try:
        with tempfile.TemporaryDirectory() as cache_dir:
            # The warm cache, filled once (by the first cold sample, or untimed).
            if numba and cold_repeats < 1:
                _seconds(FIRST_COMMAND, cache_dir, cold_timeout, aot=False)
            for repeat in range(repeats):
                if numba and repeat == 0 < cold_repeats:
                    # The first cold sample fills the warm cache.
                    times['cold'].append(_seconds(FIRST_COMMAND, cache_dir, cold_timeout,
                                                  aot=False))
                elif numba and repeat < cold_repeats:
                    with tempfile.TemporaryDirectory() as cold_dir:
                        times['cold'].append(_seconds(FIRST_COMMAND, cold_dir, cold_timeout,
                                                      aot=False))
                if numba:
                    times['warm'].append(_seconds(FIRST_COMMAND, cache_dir, timeout, aot=False))
                # This tree's and the baseline's samples in turn, which first alternating.
                trees = [('', ROOT)] + ([(' (baseline)', baseline)] if baseline else [])
                for suffix, root in trees[::1 if repeat % 2 == 0 else -1]:
                    times['aot' + suffix].append(_seconds(FIRST_COMMAND, cache_dir, timeout,
                                                          root=root))
                    if probe is not None:
                        times['node' + suffix].append(probe.first_command(cache_dir, timeout,
                                                                          root=root))
                times['rclpy init'].append(_seconds(RCLPY, cache_dir, timeout))
                for name, code in FLOOR.items():
                    times[name].append(_seconds(code, cache_dir, timeout))
    finally:
        if probe is not None:
            probe.close()
    return times


def _summary(values: List[float]) -> tuple:
    """Median, min and max of the finished samples, and how many timed out."""
    finished = [value for value in values if math.isfinite(value)]
    if not finished:
        return math.nan, math.nan, math.nan, len(values)
    return (float(np.median(finished)), float(np.min(finished)), float(np.max(finished)),
            len(values) - len(finished))


def report(times: Dict[str, List[float]], command: str) -> str:
    """Format the timings as the markdown of ``bench/results/startup.md``."""
    labels = {'node': 'controller node: process start to its first command received (target)',
              'aot': 'first command, AOT kernels (make setup)',
              'node (baseline)': 'controller node, the baseline tree (--baseline)',
              'aot (baseline)': 'first command, AOT kernels, the baseline tree (--baseline)',
              'warm': 'first command, numba, warm cache',
              'cold': 'first command, numba, cold cache (compiles every kernel)',
              'rclpy init': 'import rclpy + init + shutdown (what a node adds)',
              'python -c pass': 'python -c pass (floor)',
              'import numpy, pinocchio': 'import numpy, pinocchio (floor)'}
    warm = _summary(times['aot'])[0]
    numba_warm = _summary(times['warm'])[0] if times['warm'] else math.nan
    lines = [
        '# Start-up: process start to the first controller command',
        '',
        f'Command: `{command}`',
        '',
        machine_line(),
        '',
        'Each sample is a fresh interpreter: import the controller, build '
        "`Controller('table_4_4')`, compute one command with two spheres; timed from before "
        'the process starts. AOT: the kernels `make setup` compiles ahead of time, numba not '
        'imported; numba warm: `HQP_DMP_NO_AOT=1`, every kernel loaded from the numba cache; '
        'cold: the same with an empty `NUMBA_CACHE_DIR`. '
        f"{len(times['aot'])} samples per case ({len(times['cold'])} cold); median (min-max) s.",
        '',
        '| case | median s | min s | max s | timed out |',
        '|---|---|---|---|---|',
    ]
    for name, values in times.items():
        if not values:
            continue
        median, low, high, late = _summary(values)
        lines.append(f'| {labels[name]} | {median:.2f} | {low:.2f} | {high:.2f} | {late} |')
    with_rclpy = warm + _summary(times['rclpy init'])[0]
    node = _summary(times['node'])[0] if times['node'] else math.nan
    lines += [
        '',
        '| target | met |',
        '|---|---|',
        f'| first command <= 3 s with a warm cache (the controller node {node:.2f} s; the core '
        f"alone {warm:.2f} s with the AOT kernels, {with_rclpy:.2f} s with rclpy's start-up "
        f"added; numba's warm cache {numba_warm:.2f} s) "
        f"| {'yes' if node <= 3.0 else 'no'} |",
        '',
    ]
    if times.get('node (baseline)'):
        lines += ['| this tree / the baseline tree (same run) | median | slowest sample |',
                  '|---|---|---|']
        for case in ('node', 'aot'):
            mine, base = _summary(times[case]), _summary(times[f'{case} (baseline)'])
            lines.append(f'| {labels[case]} | {mine[0] / base[0]:.2f} | {mine[2] / base[2]:.2f} |')
        lines.append('')
    lines += [
        '`make setup` compiles every kernel ahead of time into `hqp_controller/_aot_kernels*.so` '
        '(`python -m hqp_controller.jit`) with a digest of the sources: a process whose sources '
        'match it never imports numba. When a source changed since (or `HQP_DMP_NO_AOT` is set) '
        'every kernel is compiled eagerly at import with `cache=True` instead, and numba writes '
        'the machine code next to the sources (`__pycache__`) or, for a read-only install, to its '
        'per-user cache, so only the first process after a change pays the cold time.',
    ]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Parse arguments, run, print and write the report."""
    parser = report_parser(__doc__, 'startup.md')
    parser.add_argument('--repeats', type=positive(), default=3)
    parser.add_argument('--cold-repeats', type=int, default=1,
                        help='how many of the repeats also time a cold numba cache')
    parser.add_argument('--timeout', type=positive(float), default=300.0,
                        help='longest wait for a sample with a warm cache, s')
    parser.add_argument('--cold-timeout', type=positive(float), default=1800.0,
                        help='longest wait for a sample compiling every kernel, s')
    parser.add_argument('--no-node', action='store_true',
                        help='leave out the controller node case (no rclpy in this process)')
    parser.add_argument('--no-numba', action='store_true',
                        help='leave out the numba cases (warm and cold cache) and the cold '
                             'compile that fills the warm cache')
    parser.add_argument('--baseline', default=None,
                        help='another source tree (e.g. a git worktree of main) whose node and '
                             "AOT cases are timed beside this one's; it needs its own current "
                             'AOT module (python -m hqp_controller.jit in it)')
    args = parser.parse_args()
    if not aot_in_use():
        parser.error('the AOT kernels are missing or older than the sources: run make aot '
                     'first (the AOT and node cases would time numba instead)')
    baseline = os.path.abspath(args.baseline) if args.baseline else None
    if baseline is not None and subprocess.run(
            [sys.executable, '-c', 'import sys; from hqp_controller.jit import aot_in_use; '
             'sys.exit(0 if aot_in_use() else 1)'], cwd=baseline,
            env=_environment(baseline, root=baseline)).returncode != 0:
        parser.error(f'the AOT kernels of {baseline} are missing or older than its sources')
    command = command_line(__file__)
    publish(report(run(args.repeats, args.cold_repeats, args.timeout, args.cold_timeout,
                       not args.no_node, baseline, not args.no_numba), command), args.output)


if __name__ == '__main__':
    main()
