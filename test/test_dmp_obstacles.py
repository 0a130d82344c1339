"""The DMP node reads ``/obstacles`` only when its coupling term uses obstacles.

Real rclpy nodes (their subscriptions), the real generator.
"""

from typing import Any, Iterator

from hqp_dmp.scenario import config_parameters
from hqp_dmp_ros.dmp_node import DmpNode
from hqp_dmp_ros.params import override_list
import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture
def context() -> Iterator[Context]:
    """Make an rclpy context of the test's own, shut down afterwards."""
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)


def _topics(context: Context, coupling: str) -> list[str]:
    params: dict[str, Any] = config_parameters('dmp_generator')
    params.update({'demo': 'minimum_jerk', 'demo_duration': 1.0, 'tau': 1.0,
                   'coupling': coupling})
    node = DmpNode(context=context, parameter_overrides=override_list(params))
    try:
        return [subscription.topic_name for subscription in node.subscriptions]
    finally:
        node.destroy_node()


def test_no_obstacle_subscription_without_a_coupling_term(context: Context) -> None:
    # coupling is read-only: with 'none' no marker could ever change a target.
    assert '/obstacles' not in _topics(context, 'none')
    assert '/hqp/end_effector' in _topics(context, 'none')


@pytest.mark.parametrize('coupling', ['steering', 'dynamic_potential'])
def test_a_coupling_term_subscribes_to_the_obstacles(context: Context, coupling: str) -> None:
    assert _topics(context, coupling).count('/obstacles') == 1
