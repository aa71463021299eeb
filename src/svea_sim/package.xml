<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>svea_sim</name>
  <version>0.1.0</version>
  <description>svea simulator: the flexible-joint plant (3)-(5), the offline closed-loop simulator and the paper's scenarios.</description>
  <maintainer email="maintainers@svea.invalid">svea maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>python3-setuptools</buildtool_depend>

  <exec_depend>svea_msgs_py</exec_depend>
  <exec_depend>svea_control</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>
  <test_depend>python3-lxml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
