<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bottleflip_executive</name>
  <version>0.1.0</version>
  <description>The throw executive: the state machine observe, perceive, grasp, plan, swing and release, land, report; its ROS and in-process backends; campaign records.</description>
  <maintainer email="dev@bottleflip.example.com">bottleflip developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>bottleflip_interfaces</exec_depend>
  <exec_depend>bottleflip_core</exec_depend>
  <exec_depend>bottleflip_sim</exec_depend>
  <exec_depend>bottleflip_perception</exec_depend>
  <exec_depend>bottleflip_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
