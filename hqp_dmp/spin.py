"""The ``main()`` of a node executable: init, spin until SIGINT, shut down cleanly."""

from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None) -> None:
    """Create the node after ``rclpy.init(args)``, spin it until SIGINT, then clean up.

    Args:
        make_node: builds the node (its constructor), once rclpy is initialised.
        args: command-line arguments (``--ros-args ...``); None: ``sys.argv``.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
