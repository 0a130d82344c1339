"""``hqp-dmp run SCENARIO``: the whole graph in one process, in lockstep, recorded, summarised.

One executor (``hqp_dmp.executor.LockstepExecutor``) spins, in this order, the sim bridge
(lockstep: sim time advances one control period per command), the controller, the DMP generator,
a scenario *user* node that publishes the scenario's goals and obstacles on ``/goal`` and
``/obstacles`` at their sim times as a user would, a monitor that listens to the topics for the
summary, and the MCAP recorder. Every node but the sim bridge runs on ``/clock``. The run ends
when sim time reaches the duration. Nothing in a run depends on wall time: the messages already
published when the graph is built (the sim bridge's initial state) are served before its first
period, whatever the time the graph took to build; the bridge's republish of its state for late
joiners (``lockstep_kick``) is put out of reach, as a machine stall would otherwise insert one;
and the nodes have no parameter services (nobody outside sets them; each wait has fewer
entities).

``direct=True`` (``hqp-dmp run --direct``) runs the same nodes in the same order without DDS:
messages are handed over in memory and one loop serves the callbacks (``hqp_dmp.direct``); it
gives the same commands, several times faster, for campaigns. The recording then goes through the
same recorder node and MCAP writer, fed in memory.

The summary (``hqp_dmp.run_summary``) is measured on the topics, with the sim's ground truth
where there is one: goal error (tool0 of the simulation against the last goal), minimum
clearance and contacts
(``/sim/clearance``, ``/sim/contacts``), max |q̇|/limit per joint (``/joint_states`` against
the controller's velocity bounds: ``velocity_limits`` times ``velocity_scale``), safe exits and
solver time percentiles (``/hqp/status``), the real-time factor (sim seconds per wall second),
the CPU time of the loop (``cpu_time_s``), the median and p99 wall time between successive
commands (``cycle_wall_ms_p50``, ``cycle_wall_ms_p99``) and, in direct mode, the wall time in
each node's callbacks (``node_time_s``).
"""

import argparse
from dataclasses import dataclass, field
import functools
import json
import os
import sys
from threading import Event
import time
from typing import Any, Callable

from hqp_controller.robot_description import DEFAULT_ROBOT
from hqp_dmp.direct import Bus, direct_class, DirectLoop, takes_info
from hqp_dmp.executor import LockstepExecutor, OrderedExecutor
from hqp_dmp.run_metadata import describe_run
from hqp_dmp.run_summary import format_summary, json_value, RunMonitor, summarise
from hqp_dmp.scenario import node_parameters, resolve, Scenario, ScenarioError, ScenarioObstacle
from hqp_dmp.scenario_user import ScenarioUser
from hqp_dmp_ros.controller_node import COMMAND_TOPIC, ControllerNode
from hqp_dmp_ros.dmp_node import DmpNode
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
from hqp_dmp_ros.spin import STARTUP_ERRORS
from hqp_dmp_ros.stop_signal import StopSignal
from hqp_dmp_ros.tf_publisher import live_tf_nodes
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

_SIM_TIME = [Parameter('use_sim_time', value=True)]
#: The sim bridge's ``lockstep_kick`` in a run (s): its maximum (see ``run``).
LOCKSTEP_KICK = 60.0
#: The executors ``run`` can serve the DDS graph with (``lockstep`` is not an rclpy one).
EXECUTORS = {'lockstep': LockstepExecutor, 'rclpy': OrderedExecutor, 'events': EventsExecutor}


def _make_recorder(path: str, make: Callable[..., Node], described: str = '',
                   robot: str = DEFAULT_ROBOT) -> Node | None:
    try:
        from hqp_dmp_ros.recorder import Recorder
    except ImportError:
        return None
    return make(Recorder, parameter_overrides=list(_SIM_TIME) + [
        Parameter('output', value=path), Parameter('run_metadata', value=described),
        Parameter('robot', value=robot)])


def run(scenario: Scenario, out_dir: str | None = None, record: bool = True,
        duration: float | None = None, wall_timeout: float | None = None,
        direct: bool = False, executor: str = 'lockstep', stop: Event | None = None
        ) -> dict[str, Any]:
    """Run ``scenario`` in lockstep and return its summary (see the module docstring).

    Args:
        scenario: what to run.
        out_dir: where the recording and ``summary.json`` go; nothing is written when None.
        record: record the run to the bag folder ``out_dir`` (``<out_dir name>_0.mcap``).
        duration: sim seconds to run instead of the scenario's duration.
        wall_timeout: give up after this many wall seconds (default: 20 s + 20 × duration).
        direct: run in DIRECT mode (in memory, one loop; ``hqp_dmp.direct``) instead of over
            DDS.
        executor: what serves the DDS graph: ``lockstep`` (``LockstepExecutor``), ``rclpy``
            (rclpy's own executor in a fixed node order, ``OrderedExecutor``: the path before
            ``LockstepExecutor``) or ``events`` (``rclpy.experimental.EventsExecutor``: the same
            commands here, but served in arrival order, not node order; without recording, as
            rclpy 7.1.6's fails with ``SystemError`` on the recorder); the last two for
            benchmarks. Unused in direct mode.
        stop: once set, end the run early (a signal), summary and recording still written.

    Returns:
        The summary as plain data; ``commands`` holds every command with its sim time.
    """
    duration = scenario.duration if duration is None else float(duration)
    wall_timeout = 20.0 + 20.0 * duration if wall_timeout is None else wall_timeout
    params, period = _run_parameters(scenario)
    rclpy_executor = _uses_rclpy_executor(executor, direct, record and bool(out_dir))
    context = Context()
    rclpy.init(args=[], context=context)
    bus = Bus() if direct else None
    make = _node_factory(context, bus, rclpy_executor)
    graph = _RunGraph()
    try:
        try:
            _build_graph(graph, scenario, params, period, make, context,
                         out_dir if record else None, live_tf=not direct)
        except STARTUP_ERRORS as error:
            # A node refused its parameters or its files: the scenario cannot run.
            raise ScenarioError(f'{scenario.source or scenario.name}: {error}') from None
        end_ns = int(round(duration * 1e9))
        sim = graph.sim

        def finished() -> bool:
            return sim.sim_time * 1e9 >= end_ns - 1 or (stop is not None and stop.is_set())

        serving = EXECUTORS[executor] if rclpy_executor else None
        stalled, wall_s, cpu_s, node_time = _serve(graph.nodes, serving, bus, context, finished,
                                                   wall_timeout)
        summary = summarise(scenario, sim, graph.monitor, wall_s, stalled, period)
        summary['cpu_time_s'] = cpu_s
        summary['stopped'] = stop is not None and stop.is_set()
        if node_time is not None:
            summary['node_time_s'] = node_time
        if graph.recorder is not None:
            summary['recording'] = graph.recorder.close()
    finally:
        for node in graph.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    if out_dir:
        _write_summary(out_dir, summary)
    return summary


def _node_factory(context: Context, bus: Bus | None,
                  parameter_services: bool) -> Callable[..., Node]:
    """Return ``make(cls, *args, **kwargs)``: a node in ``context``, on ``bus`` when given."""
    def make(cls: type, *args: Any, **kwargs: Any) -> Node:
        # Nobody sets parameters of this in-process graph from outside: without the six
        # parameter services per node, each wait has 36 fewer entities.
        kwargs.update(context=context, start_parameter_services=parameter_services)
        if bus is None:
            return cls(*args, **kwargs)
        return direct_class(cls)(*args, bus=bus, **kwargs)
    return make


def _serve(nodes: list[Node], executor: type[Executor] | None, bus: Bus | None,
           context: Context, finished: Callable[[], bool],
           wall_timeout: float) -> tuple[bool, float, float, dict[str, float] | None]:
    """Serve ``nodes`` until ``finished()``: with ``executor`` (an rclpy class) if given.

    Otherwise on the direct bus if given, else with the ``LockstepExecutor``.

    Returns:
        (stalled: the wall timeout passed first, wall s, process CPU s, per node CPU s on the
        direct bus or None).
    """
    wall = Clock(clock_type=ClockType.STEADY_TIME)
    started = wall.now()
    cpu_started = time.process_time()
    node_time = None
    if executor is not None:
        if executor is EventsExecutor:
            _message_only(nodes)
        stalled = _spin_rclpy(executor(context=context), nodes, finished, wall_timeout)
    else:
        loop = _loop(nodes, bus, context)
        stalled = loop.spin_until(finished, wall_timeout)
        if bus is not None:
            node_time = dict(loop.node_time)
    wall_s = (wall.now() - started).nanoseconds * 1e-9
    return stalled, wall_s, time.process_time() - cpu_started, node_time


def _run_parameters(scenario: Scenario) -> tuple[dict[str, dict[str, Any]], float]:
    """Return the three nodes' parameters for a lockstep run of ``scenario`` and its period, s."""
    params = {name: node_parameters(scenario, name)
              for name in ('controller', 'dmp_generator', 'sim_bridge')}
    params['sim_bridge']['lockstep'] = True
    # The scenario knows how its obstacles move: the ground truth follows that, not the markers.
    params['sim_bridge']['obstacle_source'] = 'scripted'
    # All subscribers are here from the start, so the bridge's republish of the last state after
    # lockstep_kick wall seconds without a command (for late joiners) is not needed; it is put
    # out of reach because a machine stall that long would insert a state between a command
    # and the next tick, and change the run.
    params['sim_bridge']['lockstep_kick'] = LOCKSTEP_KICK
    period = 1.0 / float(params['controller'].get('rate', 100.0))
    params['sim_bridge']['control_period'] = period
    return params, period


def _uses_rclpy_executor(executor: str, direct: bool, recording: bool) -> bool:
    """Whether an rclpy executor serves the graph (not lockstep, not direct).

    Raises:
        ValueError: an unknown executor, or ``events`` with a recording.
    """
    if executor not in EXECUTORS:
        raise ValueError(f'executor must be one of {sorted(EXECUTORS)}, got {executor!r}')
    rclpy_executor = executor != 'lockstep' and not direct
    if rclpy_executor and executor == 'events' and recording:
        raise ValueError("executor 'events' cannot record: rclpy 7.1.6's EventsExecutor fails "
                         'with SystemError on the recorder')
    return rclpy_executor


@dataclass
class _RunGraph:
    """The nodes of one run, in the order they are served (the sim first), and its parts."""

    nodes: list[Node] = field(default_factory=list)
    sim: SimBridgeNode | None = None
    monitor: RunMonitor | None = None
    recorder: Node | None = None


def _build_graph(graph: _RunGraph, scenario: Scenario, params: dict[str, dict[str, Any]],
                 period: float, make: Callable[..., Node], context: Context,
                 record_dir: str | None, live_tf: bool) -> None:
    """Create the run's nodes into ``graph`` (filled as they are made, so all get destroyed).

    Args:
        graph: where the nodes go.
        scenario: what runs.
        params: per node, its parameters (``_run_parameters``).
        period: the control period, s.
        make: builds a node of a class in the run's context (over DDS or the direct bus).
        context: the run's rclpy context.
        record_dir: the bag folder to record to, None for no recording.
        live_tf: add the /tf publishers (not on the direct bus, which carries the run's topics).
    """
    nodes = graph.nodes
    controller = make(ControllerNode, parameter_overrides=override_list(
        params['controller']) + _SIM_TIME)
    nodes.append(controller)
    nodes.append(make(DmpNode, parameter_overrides=override_list(
        params['dmp_generator']) + _SIM_TIME))
    _refuse_undeclared(controller, params['controller'])
    _refuse_undeclared(nodes[-1], params['dmp_generator'])

    def ground_truth(present: list[ScenarioObstacle]) -> None:
        graph.sim.set_scripted_obstacles([o.at(graph.sim.sim_time) for o in present])

    nodes.append(make(ScenarioUser, scenario, period, ground_truth))
    listener = make(Node, 'run_monitor', parameter_overrides=list(_SIM_TIME))
    nodes.append(listener)
    if live_tf:
        # A live /tf where tf2_msgs exists.
        nodes += live_tf_nodes(context=context, parameter_overrides=list(_SIM_TIME) + [
            Parameter('robot', value=scenario.robot)])
    graph.monitor = RunMonitor()
    robot = controller.controller.robot
    graph.monitor.attach(listener, list(robot.joint_names), np.asarray(robot.qd_max))
    if record_dir:
        os.makedirs(record_dir, exist_ok=True)
        graph.recorder = _make_recorder(record_dir, make, json.dumps(describe_run(
            scenario.name, scenario.source, params)), scenario.robot)
        if graph.recorder is not None:
            nodes.append(graph.recorder)
    graph.sim = make(SimBridgeNode, parameter_overrides=override_list(params['sim_bridge']))
    nodes.insert(0, graph.sim)
    _refuse_undeclared(graph.sim, params['sim_bridge'])
    if graph.recorder is not None:
        _wait_for_recorder(graph.recorder)


def _refuse_undeclared(node: Node, overrides: dict[str, Any]) -> None:
    """Refuse overrides ``node`` does not declare: rclpy ignores them, so a typo would be lost.

    Raises:
        ScenarioError: naming the node and the names.
    """
    unknown = sorted(name for name in overrides if not node.has_parameter(name))
    if unknown:
        raise ScenarioError(f'parameters.{node.get_name()}: {unknown} are not parameters of '
                            f'the {node.get_name()} node')


def _write_summary(out_dir: str, summary: dict[str, Any]) -> None:
    """Write ``summary.json`` (all but the commands) into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump({k: json_value(v) for k, v in summary.items() if k != 'commands'},
                  stream, indent=2)


def _loop(nodes: list[Node], bus: Bus | None,
          context: Context) -> DirectLoop | LockstepExecutor:
    """Return the drained loop serving ``nodes``: the direct bus's, or a lockstep executor."""
    if bus is not None:
        loop = DirectLoop(bus, nodes)
    else:
        loop = LockstepExecutor(context=context)
        for node in nodes:
            loop.add_node(node)
    loop.drain()
    return loop


def _message_only(nodes: list[Node]) -> None:
    """Give the callbacks that take the message info None for it, on every subscription.

    rclpy 7.1.6's EventsExecutor calls every subscription callback with the message alone, so
    the controller's joint-state callback, which takes the message info too, raised and no
    command was sent. On sim time the nodes do not read the info (it holds wall-clock stamps).
    """
    for node in nodes:
        for subscription in node.subscriptions:
            if takes_info(subscription.callback):
                subscription.callback = functools.partial(_without_info, subscription.callback)


def _without_info(callback: Callable[[Any, Any], None], message: Any) -> None:
    callback(message, None)


def _spin_rclpy(executor: Executor, nodes: list[Node], finished: Callable[[], bool],
                wall_timeout: float) -> bool:
    """Spin ``nodes`` with an rclpy executor until ``finished()``; True: stalled."""
    for node in nodes:
        executor.add_node(node)
    wall = Clock(clock_type=ClockType.STEADY_TIME)
    started = wall.now()
    while not finished():
        executor.spin_once(timeout_sec=0.1)
        if (wall.now() - started).nanoseconds * 1e-9 > wall_timeout:
            return True
    return False


def _wait_for_recorder(recorder: Node, timeout: float = 3.0) -> None:
    """Wait until the recorder has subscribed to the graph's topics (discovery is async)."""
    wanted = {'/joint_states', COMMAND_TOPIC, '/hqp/status', '/dmp/target', '/goal',
              '/obstacles', '/clock'}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not wanted <= set(recorder.subscribed_topics):
        recorder.discover()
        time.sleep(0.02)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='hqp-dmp run', description='Run a scenario end to end: sim bridge in lockstep, '
        'controller, DMP generator, recorder, in one process.')
    parser.add_argument('scenario', help='scenario file, or a name under config/scenarios')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default runs/<scenario name>)')
    parser.add_argument('--no-record', action='store_true', help='do not record to MCAP')
    parser.add_argument('--duration', type=float, metavar='S',
                        help="sim seconds to run instead of the scenario's duration")
    parser.add_argument('--direct', action='store_true',
                        help='direct mode: the same nodes stepped by one loop, messages in '
                        'memory instead of DDS (same commands, faster; for campaigns)')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``hqp-dmp run`` with ``argv``; returns the exit code."""
    options = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scenario = Scenario.load(resolve(options.scenario))
    except (OSError, ScenarioError) as error:
        print(f'hqp-dmp run: {error}', file=sys.stderr)
        return 2
    if options.duration is not None and not options.duration > 0.0:
        print('hqp-dmp run: --duration must be > 0', file=sys.stderr)
        return 2
    out_dir = options.out or os.path.join('runs', scenario.name)
    with StopSignal('hqp-dmp run') as stop:
        try:
            summary = run(scenario, out_dir=out_dir, record=not options.no_record,
                          duration=options.duration, direct=options.direct, stop=stop.event)
        except ScenarioError as error:
            print(f'hqp-dmp run: {error}', file=sys.stderr)
            return 2
    print(format_summary(summary))
    return 1 if summary['stalled'] else 0


if __name__ == '__main__':
    sys.exit(main())
