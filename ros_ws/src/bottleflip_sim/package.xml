<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bottleflip_sim</name>
  <version>0.1.0</version>
  <description>PyBullet simulator of the bottleflip world (KUKA iiwa + WSG 50 + water bottle): the scene, 1 kHz joint controller, contact gripper, trajectory execution with timed gripper events, throw outcome, wrist RGB-D camera, and the bottleflip_sim node (the contracts it uses live in bottleflip_core).</description>
  <maintainer email="dev@bottleflip.example.com">bottleflip developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>bottleflip_interfaces</exec_depend>
  <exec_depend>bottleflip_core</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- Python libraries from the venv (pip), named as rosdep keys. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pybullet</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
