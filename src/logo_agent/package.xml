<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>logo_agent</name>
  <version>0.1.0</version>
  <description>LOGO: reinforcement learning with sparse rewards guided by a behavior policy or offline demonstrations; robot tasks, learner and policy nodes, logo CLI.</description>
  <maintainer email="maintainers@logo-robot-learning.org">LOGO robot-learning maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the policy node needs on a robot, and all that rosdep installs: ROS messages,
       numpy and PyYAML. Inference reads the torch-free .npz policy format. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>demo_recorder</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The launch files in launch/. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Not listed, on purpose: turtlebot_sim, the in-process simulators that only training
       (learner node, logo CLI) imports. A robot copies and builds logo_agent and demo_recorder
       alone, and rosdep then installs nothing of the simulators (numba, llvmlite); a training
       machine builds the whole workspace. -->
  <!-- Deliberately not listed: torch, gymnasium, mujoco, stable-baselines3, matplotlib,
       tensorboard, tqdm, rosbags. Training machines install them pinned with
       `pip install -r requirements.txt`. rosdep would put the distribution's python3-torch
       (a different, much larger build than the pinned CPU wheel) on every robot, although
       the policy node never imports torch; most of the others have no rosdep key or only a
       pip key, which Ubuntu 24.04 refuses to install into the system Python.
       Optional at run time: twist_mux (launch/cmd_vel_mux.launch.py). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>rosgraph_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
