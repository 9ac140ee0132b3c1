<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bottleflip_perception</name>
  <version>0.1.0</version>
  <description>Bottle cap detection from the wrist depth camera and joint states: world-frame point cloud, support-plane rejection, bottle model fit, cap pose with covariance; the paper's closest-point method as a baseline; the perception node.</description>
  <maintainer email="dev@bottleflip.example.com">bottleflip developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>bottleflip_interfaces</exec_depend>
  <exec_depend>bottleflip_core</exec_depend>
  <!-- Python libraries from the venv (pip), named as rosdep keys. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
