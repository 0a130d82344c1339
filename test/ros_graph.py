"""Real rclpy graphs for tests: the package's nodes in a context of their own, one executor.

The test process has its own ROS domain (conftest.py); every node is a real one over Fast DDS.
"""

import threading
import time
from typing import Any, Callable

from hqp_dmp.executor import OrderedExecutor
from hqp_dmp.scenario import config_parameters
from hqp_dmp_ros.controller_node import ControllerNode
from hqp_dmp_ros.dmp_node import DmpNode
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

# tool0 at (0.53, 0.57, -0.47) m: the start of the thesis's arc (config/scenarios/avoid_vortex).
Q0 = [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
START = np.array([0.53, 0.57, -0.47])
SIM_TIME = [Parameter('use_sim_time', value=True)]


class RosGraph:
    """Nodes of one test in their own context, spun by one ordered executor."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.executor = OrderedExecutor(context=self.context)
        self.nodes: list[Node] = []
        self._background: threading.Thread | None = None
        self._stop = threading.Event()

    def spin_in_background(self) -> None:
        """Spin the executor in a thread of its own; ``spin_until`` then only waits."""
        def spin() -> None:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.01)
        self._background = threading.Thread(target=spin, daemon=True)
        self._background.start()

    def add(self, node: Node) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def sim(self, **params: Any) -> SimBridgeNode:
        merged = config_parameters('sim_bridge')
        merged.update({'initial_q': Q0, 'mode': 'kinematic'})
        merged.update(params)
        return self.add(SimBridgeNode(context=self.context,
                                      parameter_overrides=override_list(merged)))

    def controller(self, sim_time: bool = True, cli_args: list[str] | None = None,
                   **params: Any) -> ControllerNode:
        merged = config_parameters('controller')
        merged.update(params)
        overrides = override_list(merged) + (SIM_TIME if sim_time else [])
        return self.add(ControllerNode(context=self.context, parameter_overrides=overrides,
                                       cli_args=cli_args))

    def dmp(self, **params: Any) -> DmpNode:
        merged = config_parameters('dmp_generator')
        merged.update(params)
        return self.add(DmpNode(context=self.context,
                                parameter_overrides=override_list(merged) + SIM_TIME))

    def spin_until(self, done: Callable[[], bool], wall_timeout: float) -> bool:
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline:
            if self._background is None:
                self.executor.spin_once(timeout_sec=0.05)
            else:
                time.sleep(0.0002)
            if done():
                return True
        return False

    def remove(self, node: Node) -> None:
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def close(self) -> None:
        self._stop.set()
        if self._background is not None:
            self._background.join(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
