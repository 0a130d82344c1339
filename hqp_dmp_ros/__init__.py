"""The ROS layer: message conversions, input checks, parameters, spinning, the nodes, recording."""
