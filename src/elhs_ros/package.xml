<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_ros</name>
  <version>0.1.0</version>
  <description>Shared ROS 2 glue of the elhs nodes (library, no executables): parameters declared and validated from the elhs_core schema, QoS profiles, message conversion, diagnostics, the spin loop.</description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>elhs_msgs</exec_depend>
  <exec_depend>elhs_core</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
