<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>demo_recorder</name>
  <version>0.1.0</version>
  <description>Record robot demonstrations to rosbag2, read them into state-action datasets with rosbags, replay and inspect bags.</description>
  <maintainer email="maintainers@logo-robot-learning.org">LOGO robot-learning maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- demo_recorder.reader (which the policy node imports for its yaw helper) needs numpy
       and PyYAML only. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The launch files in launch/. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Deliberately not listed: rosbags and mcap (pip, pinned in requirements.txt), which the
       record, replay and inspect executables and the bag readers need. rosdep has only a pip
       key for rosbags and none for mcap, and Ubuntu 24.04 refuses pip installs into the
       system Python. On a robot, `ros2 bag record` writes bags these readers accept. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
