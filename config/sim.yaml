# Parameters of `ros2 run turtlebot_sim sim` (node turtlebot_sim). Use with
#   ros2 run turtlebot_sim sim --ros-args --params-file config/sim.yaml [-p key:=value ...]
# Under a namespace (-r __ns:=/robot1) the node is /robot1/turtlebot_sim; the `/**:` form below
# would match every namespace, this one matches the node at the root namespace only.
turtlebot_sim:
  ros__parameters:
    mode: realtime              # realtime (wall-clock, like Gazebo) | lockstep (1 period per cmd_vel)
    control_period: 0.1         # s of sim time per cmd_vel in lockstep
    world: empty                # empty | obstacle | cluttered | path/to/world.yaml
    robot: burger               # config/robot/<name>.yaml or a path
    cmd_vel_stamped: false      # true: geometry_msgs/TwistStamped (Jazzy TurtleBot3), false: Twist
    cmd_timeout: 0.5            # s, realtime: the robot stops when commands are older
    lidar: true
    lidar_noise_std: 0.01       # m, Gaussian (ROBOTIS's Gazebo model)
    seed: 0
    start_pose: [0.0, 0.0, 1.5707963267948966]   # x, y, yaw; [] = the world's start pose
    randomize_start: false      # reset to start_pose + U(-start_randomization, +start_randomization)
    start_randomization: [0.1, 0.1, 0.3]
    odom_rate: 30.0             # Hz, realtime (physics steps at this rate)
    scan_rate: 5.0              # Hz, realtime
    publish_clock: true         # one sim per ROS domain should own /clock
    idle_republish_period: 1.0  # s, lockstep: republish the last state when idle
    reject_factor: 10.0         # commands beyond 10x the limits are rejected (robot stops)
    physics_timestep: 0.008333333333333333   # s (1/120: 12 physics steps per 0.1 s)
    solver_iterations: 50
    solver: dantzig             # PyBullet constraint solver: dantzig (MLCP) | pgs
    odom_frame: odom
    base_frame: base_footprint
    scan_frame: base_scan
