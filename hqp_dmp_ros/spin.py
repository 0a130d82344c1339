"""The ``main()`` of a node executable: init, spin until SIGINT or SIGTERM, stop, shut down.

rclpy's own SIGINT handler shuts the context down at once: a node can then publish nothing more
(``RCLError: publisher's context is invalid``), and an arm commanded in velocity keeps its last
command. Here the signals only ask to stop: spinning ends, the node's ``stop()`` runs while the
context is still valid (the controller ramps the arm to zero at its acceleration bound and waits
until the zero is acknowledged), and only then is the node destroyed and rclpy shut down.

A node that cannot start (a bad parameter override or file, or ``--ros-args`` rcl cannot parse)
exits with status 1 and one line naming the reason, not a traceback.

Once the node is built, the objects that exist are frozen out of the garbage collector
(``gc.freeze``): full collections then look at what the node allocates while it runs, not at
the models it loaded.
"""

import contextlib
import gc
import os
import signal
import sys
import threading
from typing import Callable, Iterator

from hqp_dmp_ros.stop_signal import StopSignal
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

#: What building a node raises on bad start-up input (parameters, files): reported in one line.
STARTUP_ERRORS = (ValueError, OSError, ParameterException)


def plain_arguments(program: str, args: list[str]) -> list[str] | None:
    """Return ``args`` without their ROS arguments, or None (told on stderr) if rcl refuses them.

    Args:
        program: the command's name for the message, e.g. ``'hqp-dmp replay'``.
        args: the command line after the program name.
    """
    try:
        return rclpy.utilities.remove_ros_args([program] + args)[1:]
    except RCLError as error:
        print(f'{program}: {error}', file=sys.stderr)
        return None


@contextlib.contextmanager
def ros_session(args: list[str] | None = None, program: str | None = None
                ) -> Iterator[threading.Event]:
    """Initialise rclpy, turn SIGINT and SIGTERM into a stop request, shut down at the end.

    Args:
        args: command-line arguments (``--ros-args ...``); None: ``sys.argv``.
        program: a command's name (``hqp-dmp record``): the stop is then
            ``hqp_dmp_ros.stop_signal``'s (one line on stderr, a second signal ends the process).
            None (the nodes): a signal only sets the event, however often it comes, so that a
            node's ``stop()`` (the controller's braking ramp) always runs to its end.

    Yields:
        The event a signal sets.
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as error:
        # A --ros-args error (a missing or unparsable params file): the reason, not a traceback.
        raise SystemExit(f'{program or _executable()}: cannot start: {error}') from None
    try:
        if program is not None:
            with StopSignal(program) as stop:
                yield stop.event
        else:
            stop = threading.Event()
            previous = {s: signal.signal(s, lambda *_: stop.set())
                        for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield stop
            finally:
                for number, handler in previous.items():
                    signal.signal(number, handler)
    finally:
        rclpy.try_shutdown()


def _executable() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'node'


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None,
              program: str | None = None) -> Node:
    """Create the node after ``rclpy.init(args)``, spin it until a signal, then clean up.

    Args:
        make_node: builds the node (its constructor), once rclpy is initialised.
        args: command-line arguments (``--ros-args ...``); None: ``sys.argv``.
        program: see :func:`ros_session`; with one, what building the node raises is the
            caller's to report.

    Returns:
        The node, destroyed (its counters can still be read).
    """
    with ros_session(args, program) as stop:
        node = None
        try:
            try:
                node = make_node()
            except STARTUP_ERRORS as error:
                if program is not None:
                    raise  # a command reports its own errors
                # A node given a bad parameter or file at start: its reason, exit status 1.
                raise SystemExit(f'{_executable()}: cannot start: {error}') from None
            # What is built by now (models, compiled kernels, rclpy's types) lives as long as
            # the node: frozen out of the collector's way, a full collection no longer walks it
            # (docs/safety.md: such collections held the GIL for 120-330 ms and stopped the
            # control loop).
            gc.collect()
            gc.freeze()
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.05)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            if node is not None:
                stop_node = getattr(node, 'stop', None)
                if stop_node is not None and rclpy.ok():
                    try:
                        stop_node()
                    except Exception as error:  # noqa: B902 - destroy the node whatever happened
                        node.get_logger().error(f'stop failed: {type(error).__name__}: {error}')
                node.destroy_node()
    return node
