<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_plant_sim</name>
  <version>0.1.0</version>
  <description>ROS 2 node of the simulated electro-hydraulic cylinder: publishes CylinderState and PlantGroundTruth from the elhs_core plant model, subscribes to ValveCommand.</description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>elhs_msgs</exec_depend>
  <exec_depend>elhs_core</exec_depend>
  <exec_depend>elhs_ros</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
