<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elhs_daq_bridge</name>
  <version>0.1.0</version>
  <description>ROS 2 bridge between the bench data acquisition (CAN) and elhs_msgs: publishes CylinderState from measurements, forwards ValveCommand to the valve driver.</description>
  <maintainer email="maintainers@elhs-bench.org">elhs bench maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- A skeleton without code: it depends on nothing yet. The bridge's node adds
       what it imports (tests/installs/test_package_deps.py checks it). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
