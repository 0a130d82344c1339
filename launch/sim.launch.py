"""Launch the hqp_dmp graph on a full ROS 2 install: sim bridge, controller, DMP generator.

``ros2 launch hqp_dmp sim.launch.py [robot:=panda] [lockstep:=true] [record:=true]
[stack:=table_4_3]``

Each node reads its ``config/<node>.yaml`` from the package's share directory. The sim bridge
publishes ``/clock``; every other node runs on it (``use_sim_time``). Where the
``robot_state_publisher`` package is installed, it is started on the URDF the sim bridge
publishes on ``/robot_description`` and turns ``/joint_states`` into ``/tf`` and ``/tf_static``.
``robot:=`` (ur10, the default, ur5, ur3, panda or a URDF path) is the ``robot`` parameter of
every node, and the URDF robot_state_publisher is given.
``test/test_launch.py`` checks that this file names only executables and configuration files the
package installs, and runs the description where ``launch`` and ``launch_ros`` import.
"""

import os

from ament_index_python.packages import get_package_share_directory
from ament_index_python.packages import PackageNotFoundError
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
import yaml


def robot_state_publisher(context: LaunchContext, config: str,
                          sim_time: dict[str, bool]) -> list[Node]:
    """Return robot_state_publisher's node where that package exists, else no node.

    Its ``robot_description`` is the text the sim bridge publishes: the URDF of the ``robot``
    argument (read when the launch runs), with the mesh URIs its ``description_uris``
    (``config/sim_bridge.yaml``) selects. Its own copy of the description
    goes to a topic of its namespace, so the bridge stays the one publisher of
    ``/robot_description`` (a recording holds the description once).
    """
    try:
        get_package_share_directory('robot_state_publisher')
    except PackageNotFoundError:
        return []
    from hqp_controller.robot_description import load
    from ur10_sim_bridge.model import urdf_text
    with open(os.path.join(config, 'sim_bridge.yaml'), encoding='utf-8') as stream:
        bridge = yaml.safe_load(stream)['sim_bridge']['ros__parameters']
    description = load(LaunchConfiguration('robot').perform(context))
    urdf = urdf_text(resolve_packages=bridge.get('description_uris', 'package') == 'file',
                     description=description)
    return [Node(package='robot_state_publisher', executable='robot_state_publisher',
                 name='robot_state_publisher', output='screen',
                 parameters=[sim_time,
                             {'robot_description': ParameterValue(urdf, value_type=str)}],
                 remappings=[('robot_description', '~/robot_description')])]


def generate_launch_description() -> LaunchDescription:
    """Describe the graph of Fig. 6.1 with the MuJoCo arm (``robot:=``) in place of the robot."""
    config = os.path.join(get_package_share_directory('hqp_dmp'), 'config')
    sim_time = {'use_sim_time': True}
    lockstep = ParameterValue(LaunchConfiguration('lockstep'), value_type=bool)
    viewer = ParameterValue(LaunchConfiguration('viewer'), value_type=bool)
    stack = ParameterValue(LaunchConfiguration('stack'), value_type=str)
    mode = ParameterValue(LaunchConfiguration('mode'), value_type=str)
    robot = ParameterValue(LaunchConfiguration('robot'), value_type=str)
    return LaunchDescription([
        DeclareLaunchArgument('robot', default_value='ur10',
                              description='the arm of every node: ur10, ur5, ur3, panda or a '
                                          'URDF path'),
        DeclareLaunchArgument('lockstep', default_value='false',
                              description='advance sim time one control period per command'),
        DeclareLaunchArgument('viewer', default_value='false',
                              description='open the MuJoCo viewer (needs a display)'),
        DeclareLaunchArgument('stack', default_value='table_4_4_smooth',
                              description='controller stack preset (config/stacks)'),
        DeclareLaunchArgument('mode', default_value='tracking',
                              description='tracking (/dmp/target) or attractor (/goal)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record the graph to MCAP'),
        Node(package='hqp_dmp', executable='sim_bridge', name='sim_bridge', output='screen',
             parameters=[os.path.join(config, 'sim_bridge.yaml'),
                         {'robot': robot, 'lockstep': lockstep, 'viewer': viewer}]),
        Node(package='hqp_dmp', executable='controller', name='controller', output='screen',
             parameters=[os.path.join(config, 'controller.yaml'), sim_time,
                         {'robot': robot, 'stack': stack, 'mode': mode}]),
        Node(package='hqp_dmp', executable='dmp_generator', name='dmp_generator',
             output='screen',
             parameters=[os.path.join(config, 'dmp_generator.yaml'), sim_time,
                         {'robot': robot}]),
        Node(package='hqp_dmp', executable='record', name='recorder', output='screen',
             parameters=[sim_time, {'robot': robot}],
             condition=IfCondition(LaunchConfiguration('record'))),
        OpaqueFunction(function=robot_state_publisher, args=[config, sim_time]),
    ])
