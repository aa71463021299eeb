<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>svea_control</name>
  <version>0.1.0</version>
  <description>svea control: passive impedance control of SEA/SvEA joints through an inner torque loop (ROS-free core, tools, nodes).</description>
  <maintainer email="maintainers@svea.invalid">svea maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>python3-setuptools</buildtool_depend>

  <exec_depend>svea_msgs_py</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- rigid-body link dynamics (core/rigid_body.py): ros-jazzy-pinocchio on the robot PC, pin on PyPI -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- started by launch/svea.launch.py: robot_state_publisher always; the ros2_control
       path (ros2_control:=true) the controller manager and its two controllers.  The topic
       bridge plugin is not a key here: see docs/ros2_control.md.  joint:=sim starts the
       plant of svea_sim, which a robot PC driving the CAN joint does not need -->
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>controller_manager</exec_depend>
  <exec_depend>joint_state_broadcaster</exec_depend>
  <exec_depend>joint_trajectory_controller</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
