<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hqp_dmp</name>
  <version>0.1.0</version>
  <description>
    Hierarchical QP (HCOD, eHQP, active search) velocity control of a UR10 with collision and
    vortex/stream avoidance, a Dynamic Movement Primitive trajectory generator, a MuJoCo stand-in
    for the UR10's joint-velocity interface, and MCAP recording, replay and reports.
  </description>
  <maintainer email="hqp_dmp@example.com">hqp_dmp developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
