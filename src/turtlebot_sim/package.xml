<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>turtlebot_sim</name>
  <version>0.1.0</version>
  <description>PyBullet TurtleBot3 Burger simulator node (a drop-in for the Gazebo TurtleBot3 Burger: odom, scan, joint_states, robot_description, clock, tf) and the kinematic simulator of the LOGO paper.</description>
  <maintainer email="maintainers@logo-robot-learning.org">LOGO robot-learning maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <!-- demo_recorder.node_skeleton: what every node of the workspace shares. -->
  <exec_depend>demo_recorder</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- optional at run time: without it the node logs that /tf is off -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the simulated lidar's compiled ray casts (turtlebot_sim/raycast.py) -->
  <exec_depend>python3-numba</exec_depend>
  <!-- The launch files in launch/. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Deliberately not listed: pybullet (pip, pinned in requirements.txt; rosdep has only a
       pip key, which Ubuntu 24.04 refuses for the system Python). Optional at run time:
       robot_state_publisher (launch/sim_policy.launch.py starts it where it is installed). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
