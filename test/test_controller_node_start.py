"""The controller node's topics exist before its stack is built (issue 17's start-up).

DDS matches a new subscription with the driver's publisher in 0.1-2 s on a loaded machine
(bench/results/startup.md): created before the stack's models are built, the topics are matched
while they are, instead of after them.
"""

from typing import Any

from hqp_dmp_ros import controller_node
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from rclpy.node import Node
from ros_graph import RosGraph


def test_topics_exist_while_the_stack_is_built(graph: RosGraph, monkeypatch: Any) -> None:
    """While ``make_controller`` runs, the /joint_states subscriber and command publisher exist.

    Seen in this context's graph (the node's own entities); the node is built as before.
    """
    observer = graph.add(Node('start_observer', context=graph.context))
    seen = []
    build = controller_node.make_controller

    def observed(*args: Any) -> Any:
        seen.append((observer.count_subscribers('/joint_states'),
                     observer.count_publishers(COMMAND_TOPIC)))
        return build(*args)

    monkeypatch.setattr(controller_node, 'make_controller', observed)
    node = graph.controller()
    assert seen == [(1, 1)]
    assert node.count_subscribers('/joint_states') == 1
