# Parameters of `ros2 run logo_agent policy` (node name: policy). Use with
#   ros2 run logo_agent policy --ros-args --params-file config/policy.yaml [-p key:=value ...]
policy:
  ros__parameters:
    checkpoint: ''            # '' = the shipped policy for the task (logo_agent/pretrained/);
                              # else a .npz (torch-free), a .pt checkpoint or a run directory
    task: waypoint            # waypoint | obstacle | path/to/task.yaml; the policy must match
    control_rate: 10.0        # Hz (the task's 0.1 s control period); node clock, so it follows
                              # /clock when use_sim_time is true
    trigger: timer            # timer | odom (one command per odom: lowest latency; use it with
                              # lockstep simulators, whose time only advances on commands)
    sensor_timeout: 0.5       # s: odom (and scan: obstacle task, or the front stop once a
                              # scan came) older than this -> zero command
    waypoints: [1.0, 0.0, 2.0, 0.5]   # x1, y1, x2, y2, ... [m], odom frame, tracked in order;
                                      # a goal_pose message replaces the list. A TurtleBot3's
                                      # odom starts at (0, 0) facing +x: 1 m straight ahead,
                                      # then 1 m further and 0.5 m to the left
    odom_frame: odom          # goal_pose in another frame is refused ('' frame_id = odom)
    goal_tolerance: 0.0       # m per axis; <= 0 uses the task's (0.05)
    goal_timeout: 60.0        # s to reach each waypoint, else stop (unreachable goal); 0 = none
    max_linear: 0.22          # m/s clamp (TurtleBot3 Burger)
    max_angular: 2.84         # rad/s clamp
    stop_distance: 0.18       # m from the lidar: no forward motion while a scan return within
    stop_half_angle: 30.0     # +- this many degrees ahead is closer (0 = off)
    cmd_vel_stamped: true     # geometry_msgs/TwistStamped (Jazzy: bringup, teleop, Nav2, gz
                              # bridge); false: Twist (a bringup with enable_stamped_cmd_vel
                              # false, Humble)
    cmd_vel_frame_id: ''
    graph_check_period: 1.0   # s between looks for cmd_vel/odom/scan endpoints of another
                              # type or incompatible QoS (each logged once as an error)
    checkpoint_topic: ''      # e.g. /learner/checkpoint: hot-reload each checkpoint published
    action_selection: auto    # auto (the policy's stamp, from evaluating both when shipped;
                              # argmax without one) | argmax (deterministic) | sample (draw
                              # from the policy, as in training)
    seed: 0                   # of the sampling generator
