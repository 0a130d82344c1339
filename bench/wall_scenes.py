"""Scenes on wall time with the three processes, obstacles from a marker stream (issue 13).

Each scene starts the ``sim_bridge``, ``controller`` and ``dmp_generator`` executables, each in a
process of its own, on wall time (no ``/clock``, no lockstep), with ``config/*.yaml`` and the
scene's parameters (start, mode, stack, DMP demo and tau). This process stands where the user
and the perception system are:

* ``/obstacles``: the scene's obstacles as SPHERE markers at ``--marker-rate`` Hz (20), each
  stamped with the wall time it was measured at, its centre with Gaussian noise of ``--noise``
  m (3 mm) per axis; a vanished obstacle gets a DELETE. The controller and the DMP node read
  these, and nothing else tells them where the obstacles are.
* the simulation's ground truth: the same obstacles without noise at 100 Hz on a topic of the
  sim bridge's own (``/obstacles`` remapped to ``/sim/true_obstacles``; the sim holds each pose
  until the next, so a 0.3 m/s sphere lags its true centre by at most 3 mm);
* ``/goal`` (transient local) at ``GOAL_TIME`` s after the start.

The start (t = 0) is when the controller's commands and the sim's states flow and every reader
of the two obstacle topics is matched. Scenes:

* ``head_on_<axis>``: the tool held still (attractor, goal = where it is), a sphere of r = 0.1 m
  flying at it at 0.3 m/s from 0.7 m away, removed after 3 s, from four directions (the scene of
  ``test/test_margins.py``, here on wall time with every latency real);
* ``static_jitter_<side>``: the tool held still, a static sphere of r = 0.1 m whose mesh
  clearance from the arm is 5 cm, below and beside the tool, with the noise on its markers:
  it must cause no motion (the commanded joint speed's RMS and the tool's largest displacement
  are reported);
* the rest: the avoidable scenes of ``hqp-dmp sweep --seed SEED`` (``hqp_dmp.scenes``), first
  indices first, with the same marker stream (and its noise).

Reported per scene, from the sim's ground truth (``/sim/contacts``, ``/sim/contact_pairs``,
``/sim/clearance``): contact states and the body pairs, the minimum clearance, the tool's final
distance to the goal (``/hqp/end_effector``), the commanded-motion RMS, the commands received
over the commands of 100 Hz, and the controller's last status.

Run: ``.venv/bin/python bench/wall_scenes.py [--scenes 20] [--seed 3] [--noise 0.003]
[--marker-rate 20] [--nice -10] [--priority 50] [--sim-priority 45]
[--out bench/results/wall_scenes.md]``; ``--priority`` is the controller's ``loop_priority``
(SCHED_FIFO of its loop thread, root), ``--sim-priority`` runs the sim bridge under
``chrt -f`` (root): the simulated arm then keeps real time as the real one does, and the
"sim states of 125 Hz" column says whether it did.
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_dmp import scenes  # noqa: E402
from hqp_dmp.scenario import node_parameters, Scenario  # noqa: E402
from hqp_dmp_ros import conversions  # noqa: E402
from hqp_dmp_ros.controller_node import COMMAND_TOPIC  # noqa: E402
from hqp_dmp_ros.qos import GOAL_QOS  # noqa: E402
import numpy as np  # noqa: E402
from processes import add_scheduling_arguments, spin_in_background, stop  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from results_file import publish  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, String, UInt32  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402
from wall_scene_report import report  # noqa: E402
from wall_scene_specs import make_scenes, STILL_FROM, WallScene  # noqa: E402
import yaml  # noqa: E402

TRUTH_TOPIC = '/sim/true_obstacles'
TRUTH_RATE = 100.0
#: Hz: the sim bridge's state rate (config/sim_bridge.yaml's publish_rate).
SIM_RATE = 125.0
RATE = 100.0
GOAL_TIME = scenes.GOAL_TIME


@dataclass
class Observed:
    """What this process takes in during a scene (arrival order, wall times)."""

    commands: list = field(default_factory=list)
    contacts: list = field(default_factory=list)
    pairs: list = field(default_factory=list)
    clearance: list = field(default_factory=list)
    tool: list = field(default_factory=list)
    status: dict = field(default_factory=dict)


class User(Node):
    """The user and the perception system: goal, noisy markers, ground truth; takes in results."""

    def __init__(self) -> None:
        super().__init__('wall_scenes_user')
        self.markers = self.create_publisher(MarkerArray, '/obstacles', 10)
        self.truth = self.create_publisher(MarkerArray, TRUTH_TOPIC, 10)
        self.goals = self.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self.seen = Observed()
        self.lock = threading.Lock()
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 1000)
        self.create_subscription(UInt32, '/sim/contacts', self._on_contacts, 1000)
        self.create_subscription(String, '/sim/contact_pairs', self._on_pairs, 100)
        self.create_subscription(Float64, '/sim/clearance', self._on_clearance, 1000)
        self.create_subscription(PoseStamped, '/hqp/end_effector', self._on_tool, 1000)
        self.create_subscription(DiagnosticArray, '/hqp/status', self._on_status, 100)

    def _keep(self, name: str, value: Any, info: dict) -> None:
        # Timed by the publisher (DDS source time, this machine's clock), so that what this
        # process takes in late still counts where it happened.
        with self.lock:
            getattr(self.seen, name).append((info['source_timestamp'] * 1e-9, value))

    def _on_command(self, msg: Float64MultiArray, info: dict) -> None:
        self._keep('commands', np.array(msg.data), info)

    def _on_contacts(self, msg: UInt32, info: dict) -> None:
        self._keep('contacts', int(msg.data), info)

    def _on_pairs(self, msg: String, info: dict) -> None:
        pairs = [(p['robot'], p['other'], p['kind']) for p in json.loads(msg.data)]
        self._keep('pairs', pairs, info)

    def _on_clearance(self, msg: Float64, info: dict) -> None:
        self._keep('clearance', float(msg.data), info)

    def _on_tool(self, msg: PoseStamped, info: dict) -> None:
        p = msg.pose.position
        self._keep('tool', np.array([p.x, p.y, p.z]), info)

    def _on_status(self, msg: DiagnosticArray) -> None:
        with self.lock:
            for status in msg.status:
                self.seen.status = {'message': status.message,
                                    **{kv.key: kv.value for kv in status.values}}

    def reset(self) -> None:
        with self.lock:
            self.seen = Observed()


def _markers(obstacles: list[Ellipsoid], stamp: Any, deleted: bool) -> MarkerArray:
    if deleted:
        return MarkerArray(markers=[Marker(ns='scene', id=k, action=Marker.DELETE)
                                    for k in range(len(obstacles))])
    return MarkerArray(markers=[conversions.ellipsoid_to_marker(o, k, stamp, ns='scene')
                                for k, o in enumerate(obstacles)])


def _noisy(obstacle: Ellipsoid, rng: np.random.Generator, noise: float) -> Ellipsoid:
    return Ellipsoid(center=obstacle.center + rng.normal(0.0, noise, 3),
                     semi_axes=obstacle.semi_axes, rotation=obstacle.rotation)


def _parameters_file(scene: WallScene, directory: str) -> str:
    scenario = Scenario.from_dict(scene.scenario)
    data = {}
    for node in ('controller', 'dmp_generator', 'sim_bridge'):
        values = node_parameters(scenario, node)
        values['use_sim_time'] = False
        data[node] = {'ros__parameters': values}
    data['sim_bridge']['ros__parameters'].update(
        {'lockstep': False, 'publish_clock': False, 'obstacle_source': 'markers'})
    path = os.path.join(directory, f'{scene.name}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(data, stream)
    return path


def _start(scene: WallScene, directory: str, args: argparse.Namespace
           ) -> list[subprocess.Popen]:
    params = _parameters_file(scene, directory)
    bin_dir = os.path.dirname(sys.executable)
    first = ['nice', '-n', str(args.nice)] if args.nice else []
    # The sim stands for the arm, which keeps real time whatever the PC does: when its
    # free-running timer is late, sim time falls behind the wall time the obstacles move in.
    sim_first = ['chrt', '-f', str(args.sim_priority)] if args.sim_priority else first
    # Every thread of the controller (its DDS and executor threads too, not only the loop).
    controller_first = (['chrt', '-f', str(args.controller_chrt)] if args.controller_chrt
                        else first)
    starts = {'sim_bridge': sim_first, 'controller': controller_first, 'dmp_generator': first}
    processes = []
    for executable, extra in (('sim_bridge', ['-r', f'/obstacles:={TRUTH_TOPIC}']),
                              ('controller', ['-p', f'loop_priority:={args.priority}']),
                              ('dmp_generator', [])):
        log = open(os.path.join(directory, f'{scene.name}_{executable}.log'), 'w')
        processes.append(subprocess.Popen(
            starts[executable] + [os.path.join(bin_dir, executable), '--ros-args',
                                  '--params-file', params] + extra,
            stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ)))
    return processes


def _wait(condition: Any, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return bool(condition())


def _ready(user: User) -> bool:
    seen = user.seen
    return (len(seen.commands) > 20 and len(seen.clearance) > 20 and len(seen.tool) > 0
            and user.markers.get_subscription_count() >= 2
            and user.truth.get_subscription_count() >= 1
            and user.goals.get_subscription_count() >= 2)


def _feed(user: User, scene: WallScene, seconds: float, noise: float, marker_rate: float,
          rng: np.random.Generator) -> float:
    """Publish the goal, the noisy markers and the ground truth for ``seconds``.

    Returns:
        The start, s of wall time (``time.time``: the clock of DDS source times).
    """
    t0, wall = time.monotonic(), time.time()
    goal_sent = vanished = False
    next_marker = 0.0
    tick = 0
    while True:
        tick += 1
        t = time.monotonic() - t0
        if t >= seconds:
            return wall
        if not goal_sent and t >= GOAL_TIME:
            user.goals.publish(conversions.array_to_point(
                scene.goal, conversions.seconds_to_stamp(time.time())))
            goal_sent = True
        gone = t >= scene.vanish
        truth = [o.at(t) for o in scene.obstacles]
        if not (gone and vanished):
            user.truth.publish(_markers(truth, conversions.Time(), gone))
            if t >= next_marker or gone:
                # Stamped with the time the detector saw it, not the time it is sent.
                stamp = conversions.seconds_to_stamp(time.time())
                user.markers.publish(_markers([_noisy(o, rng, noise) for o in truth], stamp,
                                              gone))
                next_marker += 1.0 / marker_rate
            vanished = gone
        time.sleep(max(0.0, t0 + tick / TRUTH_RATE - time.monotonic()))


def _window(samples: list, t0: float, start: float, end: float) -> list:
    return [v for t, v in samples if t0 + start <= t < t0 + end]


def _drain(user: User) -> None:
    """Wait until the last messages of the stopped processes have come in (1 s of quiet)."""
    deadline = time.monotonic() + 30.0
    count, quiet = -1, time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - quiet < 1.0:
        with user.lock:
            now = len(user.seen.contacts) + len(user.seen.commands)
        if now != count:
            count, quiet = now, time.monotonic()
        time.sleep(0.05)


def run_scene(user: User, scene: WallScene, directory: str, args: argparse.Namespace,
              index: int) -> dict[str, Any]:
    """Run one scene with its three processes; return its row."""
    seconds = scene.seconds
    user.reset()
    processes = _start(scene, directory, args)
    try:
        if not _wait(lambda: _ready(user), 180.0):
            return {'name': scene.name, 'kind': scene.kind, 'error': 'the graph did not start'}
        t0 = _feed(user, scene, seconds, args.noise, args.marker_rate,
                   np.random.default_rng([args.seed, index]))
    finally:
        stop(processes)
    _drain(user)
    with user.lock:
        seen = user.seen
    contacts = _window(seen.contacts, t0, 0.0, seconds)
    clearance = [c for c in _window(seen.clearance, t0, 0.0, seconds) if math.isfinite(c)]
    commands = np.array(_window(seen.commands, t0, 0.0, seconds))
    still = np.array(_window(seen.commands, t0, STILL_FROM, seconds))
    tools = np.array(_window(seen.tool, t0, 0.0, seconds))
    return {
        'name': scene.name, 'kind': scene.kind, 'label': scene.label,
        'mode': scene.scenario.get('mode', ''), 'obstacles': len(scene.obstacles),
        'moving': sum(o.moving for o in scene.obstacles),
        'contact_states': int(sum(c > 0 for c in contacts)), 'states': len(contacts),
        'pairs': sorted({p for pairs in _window(seen.pairs, t0, 0.0, seconds) for p in pairs}),
        'min_clearance': min(clearance) if clearance else math.inf,
        'goal_error': float(np.linalg.norm(tools[-1] - scene.goal)) if len(tools) else math.nan,
        'tool_travel': float(np.max(np.linalg.norm(tools - scene.goal, axis=1)))
        if len(tools) else math.nan,
        'command_rms': float(np.sqrt(np.mean(still ** 2))) if len(still) else math.nan,
        'kept': 100.0 * len(commands) / (seconds * RATE),
        'sim_kept': 100.0 * len(contacts) / (seconds * SIM_RATE),
        'status': seen.status.get('message', ''),
        'rejected_obstacles': seen.status.get('rejected_obstacles', ''),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the scenes and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=20, help='scenes (the first six are the '
                        'head-on and static-jitter ones)')
    parser.add_argument('--seed', type=int, default=3, help='sweep seed of the other scenes')
    parser.add_argument('--noise', type=float, default=0.003,
                        help='marker centre noise, m (standard deviation per axis)')
    parser.add_argument('--marker-rate', type=float, default=20.0, help='/obstacles rate, Hz')
    add_scheduling_arguments(parser, 'run the three processes under nice -n NICE (root for < 0)')
    parser.add_argument('--sim-priority', type=int, default=0,
                        help='run the sim bridge under chrt -f N (root): the simulated arm '
                        'keeps real time as the real one does')
    parser.add_argument('--controller-chrt', type=int, default=0,
                        help='run the whole controller process under chrt -f N (root)')
    parser.add_argument('--only', default='', help='comma-separated scene names to run')
    parser.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results',
                                                      'wall_scenes.md'))
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    if args.nice:
        os.nice(args.nice)  # this process times the scene and feeds the markers: same priority
    chosen = make_scenes(args.scenes, args.seed)
    if args.only:
        names = set(args.only.split(','))
        chosen = [s for s in chosen if s.name in names]
    rclpy.init()
    user = User()
    spinner = spin_in_background(user)
    rows = []
    started = time.monotonic()
    try:
        with tempfile.TemporaryDirectory(prefix='wall_scenes_') as directory:
            for index, scene in enumerate(chosen):
                row = run_scene(user, scene, directory, args, index)
                rows.append(row)
                print(json.dumps(row, default=str), flush=True)
    finally:
        rclpy.try_shutdown()
        spinner.join(timeout=5.0)
    args.wall = time.monotonic() - started
    args.load = os.getloadavg()
    publish(report(rows, args), args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
