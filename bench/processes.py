"""What the wall-time benchmarks share to run a graph.

The node processes they start (their scheduling options, stopping them) and the benchmark's own
node, spun in a background thread.
"""

import argparse
import signal
import subprocess
import sys
import threading
from typing import List

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def add_scheduling_arguments(parser: argparse.ArgumentParser, nice_help: str) -> None:
    """Add ``--nice`` (``nice -n`` of the processes ``nice_help`` names) and ``--priority``."""
    parser.add_argument('--nice', type=int, default=0, help=nice_help)
    parser.add_argument('--priority', type=int, default=0,
                        help="the controller's loop_priority (SCHED_FIFO of its control loop "
                        'thread; root)')


def stop(processes: List[subprocess.Popen], timeout: float = 30.0) -> None:
    """Stop the processes as Ctrl-C does (SIGINT); kill one not gone within ``timeout`` s."""
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    for process in processes:
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def start_busy(count: int) -> List[subprocess.Popen]:
    """Start ``count`` CPU-bound ``while True: pass`` processes (the load beside a bench)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(count)]


def kill(processes: List[subprocess.Popen]) -> None:
    """Kill the processes (busy loops: they have nothing to stop cleanly) and reap them."""
    for process in processes:
        process.kill()
        process.wait()


def spin_in_background(node: Node) -> threading.Thread:
    """Spin ``node`` in a daemon thread until rclpy shuts down; return the thread (started)."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:
        try:
            executor.spin()
        except ExternalShutdownException:
            pass  # rclpy shut down at the end of the run

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    return thread
