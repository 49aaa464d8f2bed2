<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the elhs node suite: the MCAP recorder node, the run orchestrator (make run), bag recovery and run summary, the real-time benchmark, and a launch file for ros2 launch.</description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>elhs_msgs</exec_depend>
  <exec_depend>elhs_core</exec_depend>
  <exec_depend>elhs_lab</exec_depend>
  <exec_depend>elhs_ros</exec_depend>
  <exec_depend>elhs_plant_sim</exec_depend>
  <exec_depend>elhs_controller</exec_depend>
  <exec_depend>elhs_daq_bridge</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
