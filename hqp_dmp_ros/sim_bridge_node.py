"""ROS 2 shell of the simulated UR10: the joint-velocity interface of the UR driver.

Subscribes ``/forward_velocity_controller/commands`` (std_msgs/Float64MultiArray, UR driver joint
order) and ``/obstacles`` (visualization_msgs/MarkerArray); publishes ``/joint_states``,
``/clock``, ``/robot_description`` (transient local), and the simulation's ground truth
``/sim/clearance`` (std_msgs/Float64, m, to the obstacles), ``/sim/contacts`` (std_msgs/UInt32:
how many pairs of bodies touch, the robot with the environment, an obstacle or itself) and
``/sim/contact_pairs`` (std_msgs/String, JSON ``[{"robot", "other", "kind"}]``, see
``ur10_sim_bridge.sim.Contact``; sent with each state that has contacts, and once ``[]`` when
they end).

Two ways to run:

* free-running (default): a wall timer steps the simulation by ``1 / publish_rate`` of sim time
  per tick (125 Hz like a CB3), scaled by ``real_time_factor``; commands take effect on arrival.
* ``lockstep``: sim time advances exactly ``control_period`` per received command, then the new
  state and ``/clock`` are published. Nothing depends on wall time, so a run is deterministic and
  as fast as the graph can go. The clock is started by one period of the held (zero) command once
  a command publisher is matched; if no command comes for ``lockstep_kick`` wall seconds the last
  state and clock are published again, for subscribers that joined late.

Obstacles (``obstacle_source``): with ``markers`` (default) each simulated obstacle is where its
last ``/obstacles`` marker put it, held until the next one: the ground truth follows what a
perception system reports and never invents motion from it. With ``scripted`` markers are
ignored and a scenario runner gives the exact obstacles, moving at their velocities, with
``set_scripted_obstacles``.

Parameter requests rclpy cannot parse are refused (``hqp_dmp_ros.params.GuardedParameterService``).

Sim time is kept as an integer count of nanoseconds, so control periods line up exactly with the
controller's timer on the same clock.
"""

import json
import math
import os
from typing import Sequence

from hqp_controller import environment
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.robot_description import DEFAULT_ACCELERATION_LIMIT, load
from hqp_dmp_ros import conversions
from hqp_dmp_ros.obstacle_input import CappedTracker
from hqp_dmp_ros.package_files import environment_file
from hqp_dmp_ros.params import declare, declare_robot, GuardedParameterService, Param
from hqp_dmp_ros.params import with_defaults
from hqp_dmp_ros.spin import spin_node
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String, UInt32
from ur10_sim_bridge.model import OBSTACLE_SLOTS
from ur10_sim_bridge.sim import TIMESTEP, UR10Sim
from visualization_msgs.msg import MarkerArray

COMMAND_TOPIC = '/forward_velocity_controller/commands'
_STEP_NS = int(round(TIMESTEP * 1e9))
#: The default arm's start posture, rad (its description's ``initial``).
HOME_Q = list(load().initial)

PARAMETERS = (
    Param('mode', 'servo', 'Simulation: servo (MuJoCo dynamics with velocity servos) or '
          'kinematic (exact integration).', choices=('servo', 'kinematic'), read_only=True),
    Param('lockstep', False, 'Advance sim time by control_period per received command instead '
          'of running in real time.', read_only=True),
    Param('control_period', 0.01, 'Sim time advanced per command in lockstep, s; a multiple of '
          'the 2 ms physics step, equal to 1 / the controller rate.', low=0.002, high=1.0,
          read_only=True),
    Param('publish_rate', 125.0, 'Free-running: joint state (and clock) rate in sim time, Hz; '
          '1 / rate must be a multiple of the 2 ms physics step.', low=1.0, high=500.0,
          read_only=True),
    Param('real_time_factor', 1.0, 'Free-running: sim seconds per wall second.', low=0.01,
          high=100.0, read_only=True),
    Param('initial_q', HOME_Q, "Initial joint positions, rad, in the robot description's joint "
          "order (the UR driver's); default the description's start posture.", low=-2 * math.pi,
          high=2 * math.pi, length=len(HOME_Q), read_only=True),
    Param('command_timeout', 0.0, 'Seconds of sim time without a command after which the held '
          'command ramps to zero; 0 holds it forever, like the real UR driver.', low=0.0,
          high=10.0, read_only=True),
    Param('timeout_deceleration', DEFAULT_ACCELERATION_LIMIT, 'Deceleration of that ramp, '
          "rad/s^2; default the robot's acceleration limit.", low=0.1,
          high=100.0, read_only=True),
    Param('publish_clock', True, 'Publish /clock (sim time) for nodes with use_sim_time.',
          read_only=True),
    Param('frame_id', 'base_link', 'Frame of obstacle markers and of the robot base.',
          read_only=True),
    Param('lockstep_kick', 0.5, 'Lockstep: wall seconds without a command after which the last '
          'state and clock are published again.', low=0.05, high=60.0),
    Param('description_uris', 'package', 'Mesh URIs in /robot_description: package:// (ROS '
          'installs with example-robot-data) or file:// paths of this machine.',
          choices=('package', 'file'), read_only=True),
    Param('viewer', False, 'Open the MuJoCo viewer (only when a display is present).',
          read_only=True),
    Param('obstacle_source', 'markers', 'Simulated obstacles: markers (each where its last '
          '/obstacles marker put it, held until the next one, velocity 0) or scripted '
          '(SimBridgeNode.set_scripted_obstacles, moving exactly; markers ignored).',
          choices=('markers', 'scripted'), read_only=True),
)


def _period_check(values: dict[str, object]) -> str | None:
    for name, period in (('control_period', values['control_period']),
                         ('publish_rate', 1.0 / float(values['publish_rate']))):
        steps = float(period) / TIMESTEP
        if abs(steps - round(steps)) > 1e-6:
            return f'{name} gives a period of {period} s, not a multiple of {TIMESTEP} s'
    return None


class SimBridgeNode(Node):
    """The UR10 simulation behind the UR driver's topics (see the module docstring)."""

    def __init__(self, **kwargs: object) -> None:
        """Create the node; ``kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""
        # rclpy's parameter services end the node on a request they cannot parse: the guarded
        # ones instead (none when the caller asks for none, as an in-process run does).
        services = kwargs.pop('start_parameter_services', True)
        super().__init__('sim_bridge', start_parameter_services=False, **kwargs)
        description = declare_robot(self)
        params = declare(self, with_defaults(PARAMETERS, {
            'initial_q': list(description.initial),
            # One deceleration for every joint: the least joint bound, which each can give.
            'timeout_deceleration': min(description.qdd_max)}), _period_check)
        self._parameter_service = GuardedParameterService(self) if services else None
        timeout = float(params['command_timeout'])
        self._sim = UR10Sim(mode=str(params['mode']), q0=list(params['initial_q']),
                            command_timeout=timeout if timeout > 0.0 else None,
                            timeout_deceleration=float(params['timeout_deceleration']),
                            robot=description,
                            environment=environment.load(environment_file()))
        self._lockstep = bool(params['lockstep'])
        self._period_ns = int(round(float(params['control_period']) * 1e9))
        self._publish_ns = int(round(1e9 / float(params['publish_rate'])))
        self._time_ns = 0
        self._frame_id = str(params['frame_id'])
        # Ground truth never invents motion: poses only, no velocity estimate. Capped: thousands
        # of markers in one message would stall this node's timers.
        self._tracker = CappedTracker(frame_id=self._frame_id, estimate_velocity=False)
        self._scripted = params['obstacle_source'] == 'scripted'
        self._told_scripted = False
        self._applied: tuple = ()
        self.commands_received = 0
        self.commands_rejected = 0
        self._last_command_wall = None

        self._create_interfaces(params)
        how = self._start_timers(params)
        if params['viewer']:
            if os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY'):
                self._sim.launch_viewer()
            else:
                self.get_logger().warning('viewer requested but no display is present: '
                                          'running without it')
        self._publish_state()
        self.get_logger().info(f'UR10 simulation ({params["mode"]}) started {how}, q0 = '
                               f'{np.round(self._sim.state()[1], 3).tolist()}')

    def _create_interfaces(self, params: dict[str, object]) -> None:
        """Create the publishers (the robot description latched) and the subscriptions."""
        self._joint_pub = self.create_publisher(JointState, '/joint_states', 10)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10)
                           if params['publish_clock'] else None)
        self._clearance_pub = self.create_publisher(Float64, '/sim/clearance', 10)
        self._contacts_pub = self.create_publisher(UInt32, '/sim/contacts', 10)
        self._pairs_pub = self.create_publisher(String, '/sim/contact_pairs', 10)
        self._touching = False
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._description_pub = self.create_publisher(String, '/robot_description', latched)
        self._description_pub.publish(String(data=self._sim.robot_description(
            resolve_packages=params['description_uris'] == 'file')))

        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, 10)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles, 10)

    def _start_timers(self, params: dict[str, object]) -> str:
        """Start the lockstep watch or the free-running timer; return how the sim runs."""
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self._lockstep:
            self._started = False
            self.create_timer(0.05, self._on_lockstep_watch, clock=self._wall)
            how = f'lockstep, {self._period_ns * 1e-9:g} s of sim time per command'
        else:
            period = self._publish_ns * 1e-9 / float(params['real_time_factor'])
            self.create_timer(period, self._on_free_run, clock=self._wall)
            how = (f'free-running at {1e9 / self._publish_ns:g} Hz, real-time factor '
                   f'{params["real_time_factor"]:g}')
        return how

    @property
    def sim(self) -> UR10Sim:
        """The simulation core (for tests and the scenario runner)."""
        return self._sim

    @property
    def sim_time(self) -> float:
        """Current sim time, s."""
        return self._time_ns * 1e-9

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            self._sim.set_command(list(msg.data))
        except ValueError as error:
            self.commands_rejected += 1
            self.get_logger().warning(f'refused command ({self.commands_rejected} so far), '
                                      f'keeping the previous one: {error}',
                                      throttle_duration_sec=1.0)
            return
        self.commands_received += 1
        if self._lockstep:
            self._started = True
            self._last_command_wall = self._wall.now()
            self._advance(self._period_ns)

    def set_scripted_obstacles(self, obstacles: Sequence[Ellipsoid]) -> None:
        """Replace the simulated obstacles by ``obstacles`` exactly (``obstacle_source`` scripted).

        Each moves at its own constant ``velocity`` from the current sim time until the next call
        (``UR10Sim.set_obstacles``): a scenario runner calls this whenever its obstacles appear,
        vanish or change course, and the simulation needs no marker stream to know where they are.

        Args:
            obstacles: ellipsoids in base_link, at most ``OBSTACLE_SLOTS`` of them.

        Raises:
            ValueError: ``obstacle_source`` is not scripted, or the obstacles are malformed or
                too many (the previous ones are kept).
        """
        if not self._scripted:
            raise ValueError('set_scripted_obstacles needs the parameter obstacle_source = '
                             'scripted; with markers the simulation follows /obstacles')
        self._sim.set_obstacles(list(obstacles))

    def _on_obstacles(self, msg: MarkerArray) -> None:
        if self._scripted:
            # rclpy's once=True still inspects the caller's frame on every call (~1 ms).
            if not self._told_scripted:
                self.get_logger().info('obstacle_source is scripted: /obstacles markers do not '
                                       'move the simulated obstacles')
                self._told_scripted = True
            return
        for problem in self._tracker.apply(msg, self.sim_time):
            self.get_logger().warning(f'ignored obstacle marker: {problem}',
                                      throttle_duration_sec=1.0)
        self._sync_obstacles()

    def _sync_obstacles(self) -> None:
        obstacles = self._tracker.obstacles(self.sim_time)
        signature = tuple(id(o) for o in obstacles)
        if signature == self._applied:
            return
        slots = OBSTACLE_SLOTS
        if len(obstacles) > slots:
            self.get_logger().warning(f'{len(obstacles)} obstacles but only {slots} simulated: '
                                      f'the first {slots} by name are used',
                                      throttle_duration_sec=5.0)
        self._sim.set_obstacles(obstacles[:slots])
        self._applied = signature

    def _advance(self, duration_ns: int) -> None:
        self._sim.step(duration_ns * 1e-9)
        self._time_ns += duration_ns
        if not self._scripted:
            self._sync_obstacles()
        self._publish_state()

    def _on_free_run(self) -> None:
        self._advance(self._publish_ns)

    def _on_lockstep_watch(self) -> None:
        if not self._started:
            if self.count_publishers(COMMAND_TOPIC) > 0:
                self._started = True
                self._last_command_wall = self._wall.now()
                self.get_logger().info('lockstep: a controller is connected, starting the '
                                       'clock with one period of the held command')
                self._advance(self._period_ns)
            return
        idle = (self._wall.now() - self._last_command_wall).nanoseconds * 1e-9
        if idle >= float(self.get_parameter('lockstep_kick').value):
            self._last_command_wall = self._wall.now()
            self.get_logger().info(f'lockstep: no command for {idle:.2f} s, publishing the state '
                                   f'at {self.sim_time:.3f} s again', throttle_duration_sec=5.0)
            self._publish_state()

    def _publish_state(self) -> None:
        stamp = conversions.nanoseconds_to_stamp(self._time_ns)
        _, q, qdot = self._sim.state()
        self._joint_pub.publish(conversions.arrays_to_joint_state(self._sim.joint_names, q, qdot,
                                                                  stamp))
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=stamp))
        self._clearance_pub.publish(Float64(data=float(self._sim.clearance())))
        pairs = self._sim.contact_pairs()
        self._contacts_pub.publish(UInt32(data=len(pairs)))
        if pairs or self._touching:
            self._pairs_pub.publish(String(data=json.dumps([p._asdict() for p in pairs])))
        self._touching = bool(pairs)

    def destroy_node(self) -> None:
        """Close the viewer, then destroy the node."""
        self._sim.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the sim bridge until SIGINT (``ros2 run hqp_dmp sim_bridge``)."""
    spin_node(SimBridgeNode, args)
