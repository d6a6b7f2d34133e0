<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>qf_ros</name>
  <version>0.1.0</version>
  <description>The ROS runtime of qf: settings tables, QoS, the lean executor and node, the local hand-off, CDR codecs, the interface type of each action, bootstrap and run_node.</description>
  <maintainer email="dev@qf.invalid">qf developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>qf_core</exec_depend>
  <exec_depend>qf_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
