<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_daq_bridge</name>
  <version>0.1.0</version>
  <description>ROS 2 bridge between the bench data acquisition (CAN) and elhs_msgs: publishes CylinderState from measurements, forwards ValveCommand to the valve driver.</description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>elhs_msgs</exec_depend>
  <exec_depend>elhs_core</exec_depend>
  <exec_depend>elhs_ros</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools</exec_depend>
  <exec_depend>python3-can-remote-pip</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
