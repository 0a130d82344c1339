"""Live TF only where tf2_msgs exists; otherwise one log line says what is missing."""

from graph_samples import SpinningContext
from hqp_dmp_ros import tf_publisher
import pytest


def test_without_tf2_msgs_no_node_and_one_message(capfd):
    if tf_publisher.tf2_message_class() is not None:
        pytest.skip('tf2_msgs is installed here: the live publisher runs instead')
    ros = SpinningContext()
    try:
        assert tf_publisher.live_tf_nodes(context=ros.context) == []
    finally:
        ros.shutdown()
    logged = capfd.readouterr().err
    assert logged.count('tf2_msgs is not importable') == 1
    assert '/tf and /tf_static are not published live' in logged
