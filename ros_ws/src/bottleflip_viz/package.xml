<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bottleflip_viz</name>
  <version>0.1.0</version>
  <description>What a throw looks like and what it recorded: the scene (robot, gripper, bottle, platforms, camera frustum, planned swing, release point, predicted and actual flight, outcome) as visualization_msgs/MarkerArray and as a live 3-D view in a browser (viser, loopback only); ROS 2 bags of throws in MCAP.</description>
  <maintainer email="dev@bottleflip.example.com">bottleflip developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>bottleflip_interfaces</exec_depend>
  <exec_depend>bottleflip_core</exec_depend>
  <!-- Python libraries from the venv (pip), named as rosdep keys. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pinocchio</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
