# Parameters of `ros2 run turtlebot_sim sim` (node turtlebot_sim). These are the node's own
# defaults: a drop-in for ROBOTIS's Jazzy turtlebot3_gazebo + ros_gz_bridge with the Burger.
# Use with
#   ros2 run turtlebot_sim sim --ros-args --params-file config/sim.yaml [-p key:=value ...]
# Under a namespace (-r __ns:=/robot1) the node is /robot1/turtlebot_sim; the `/**:` form below
# would match every namespace, this one matches the node at the root namespace only.
turtlebot_sim:
  ros__parameters:
    mode: realtime              # realtime (wall-clock, like Gazebo) | lockstep (1 period per cmd_vel)
    control_period: 0.1         # s of sim time per cmd_vel in lockstep
    world: empty                # empty | obstacle | cluttered | path/to/world.yaml
    robot: burger               # config/robot/<name>.yaml or a path
    cmd_vel_stamped: true       # true: geometry_msgs/TwistStamped (Jazzy TurtleBot3, gz bridge), false: Twist
    cmd_timeout: 0.0            # s, realtime: 0 holds the last command (like the robot); > 0 stops when older
    lidar: true
    lidar_model: ideal          # ideal (+inf beyond range) | gazebo (360 beams 6.28/359 apart) | lds01 (0.0 = no return) | lds02 (NaN bins, varying count) | lds03 (NaN, varying count)
    odom_source: ground_truth   # ground_truth | wheels (integrated from the wheel joints, as gz diff-drive)
    lidar_noise_std: 0.01       # m, Gaussian (ROBOTIS's Gazebo model)
    seed: 0
    start_pose: [0.0, 0.0, 0.0] # x, y, yaw (Gazebo / a real robot's odom: facing +x); [] = the world's own
                                # start pose. Obstacles keep their place relative to the start.
    randomize_start: false      # reset to start_pose + U(-start_randomization, +start_randomization)
    start_randomization: [0.1, 0.1, 0.3]
    odom_rate: 30.0             # Hz, realtime (physics steps at this rate)
    scan_rate: 5.0              # Hz, realtime
    publish_clock: true         # one sim per ROS domain should own /clock
    publish_tf: true            # /tf + /tf_static where tf2_msgs is installed (else one log line)
    cmd_vel_check_period: 2.0   # s, how often to look for cmd_vel publishers of the wrong type / QoS
    idle_republish_period: 1.0  # s, lockstep: republish the last state when idle
    reject_factor: 10.0         # commands beyond 10x the limits are rejected (robot stops)
    physics_timestep: 0.016666666666666666   # s (1/60: 6 physics steps per 0.1 s)
    solver_iterations: 50
    solver: dantzig             # PyBullet constraint solver: dantzig (MLCP) | pgs
    odom_frame: odom
    base_frame: base_footprint
    scan_frame: base_scan
