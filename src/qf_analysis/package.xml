<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>qf_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of recorded qf runs: typed run data from a bag, the paper's metrics and figures, the report and the run summary.</description>
  <maintainer email="dev@qf.invalid">qf developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>qf_agent</exec_depend>
  <exec_depend>qf_bag</exec_depend>
  <exec_depend>qf_mission</exec_depend>
  <exec_depend>qf_ground_station</exec_depend>
  <exec_depend>qf_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-control</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>qf_core</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
