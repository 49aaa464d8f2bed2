<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_lab</name>
  <version>0.1.0</version>
  <description>
    ROS-free lab tooling of the elhs bench suite: the paper's experiments, tuning,
    the comparison, figures, the offline CLI, the core benchmark, and reading,
    recovering and scoring MCAP bags from their embedded definitions. Imports no rclpy.
  </description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>elhs_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
