"""An executor whose callback order does not change from run to run."""

from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


class OrderedExecutor(SingleThreadedExecutor):
    """A single-threaded executor that serves its nodes in the order they were added.

    rclpy keeps an executor's nodes in a set, whose order follows memory addresses and so
    changes from run to run; with a fixed order, and Fast DDS delivering within the process
    before ``publish`` returns, the callbacks of a lockstep run happen in the same order every
    time, which makes the run reproducible.
    """

    def __init__(self, **kwargs: Any) -> None:
        """Create the executor; ``kwargs`` go to ``SingleThreadedExecutor``."""
        super().__init__(**kwargs)
        self._order: list[Node] = []

    def add_node(self, node: Node) -> bool:
        """Add ``node`` after the nodes added before it."""
        added = super().add_node(node)
        if added:
            self._order.append(node)
        return added

    def remove_node(self, node: Node) -> None:
        """Stop serving ``node``."""
        super().remove_node(node)
        if node in self._order:
            self._order.remove(node)

    def get_nodes(self) -> list[Node]:
        """Return the nodes in the order they were added."""
        with self._nodes_lock:
            return [node for node in self._order if node in self._nodes]
