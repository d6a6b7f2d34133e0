<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>qf_client</name>
  <version>0.1.0</version>
  <description>The Python scripting API of a qf run: find its formations, fly them by the ground stations' actions and services, sleep on the run's clock.</description>
  <maintainer email="dev@qf.invalid">qf developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>qf_interfaces</exec_depend>
  <exec_depend>qf_core</exec_depend>
  <exec_depend>qf_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
