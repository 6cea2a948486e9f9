# Obstacle avoidance (paper, appendix F). Loaded by logo_agent.tasks.load_task('obstacle').
# State: the waypoint state plus the minimum lidar range of six 60-degree sectors (9 dims).
task:
  name: obstacle
  # G [m]: the paper leaves it unstated. Waypoints lie within sqrt(2) m of the start, so 2 m
  # leaves about a metre to overshoot before the episode ends.
  boundary: 2.0
  goal_tolerance: 0.05      # reached when |x - x_w| <= 0.05 and |y - y_w| <= 0.05 [m]
  episode_seconds: 20.0     # truncation (200 control periods)
  control_period: 0.1       # [s] per action
  # The paper's geometry: the robot at the origin facing +x (Gazebo's spawn, a real robot's
  # odometry), so the waypoints (x_w, 1) lie 45-135 degrees to its left, some behind it.
  # [0, 0, 1.5707963267948966] (facing +y) puts every waypoint within 45 degrees ahead: an
  # easier exploration problem (benchmarks/results/task_geometry.md measures both).
  start_pose: [0.0, 0.0, 0.0]
  waypoint_x_range: [-1.0, 1.0]                # x_w ~ U[-1, 1]
  waypoint_y: 1.0                              # y_w = 1
  lidar_sectors: 6           # sector k centred k*60 degrees CCW from straight ahead
  lidar_range_max: 3.5      # LDS-01 range; +inf (REP-117) reads as 3.5
  collision_penalty: -1.0   # reward on collision, and the episode ends
  # Backends without contact sensing (ROS) call a beam closer than this a collision [m]: the
  # LDS-01 reads nothing below 0.12 m and the Burger body reaches ~0.10 m from the lidar.
  collision_range: 0.15
  # turtlebot_sim world with the fixed obstacle: a 0.2 m cylinder 0.5 m to the start's left
  world: paper_obstacle
  # 3 linear speeds x 5 turn rates, inside the Burger's limits (0.22 m/s, 2.84 rad/s).
  # v = 0 turns in place (a waypoint is up to 135 degrees off the start heading); 0.22 m/s is
  # the top speed; omega up to 1.5 rad/s turns 0.15 rad per period.
  actions:
    - [0.00, -1.50]
    - [0.00, -0.75]
    - [0.00, 0.00]
    - [0.00, 0.75]
    - [0.00, 1.50]
    - [0.11, -1.50]
    - [0.11, -0.75]
    - [0.11, 0.00]
    - [0.11, 0.75]
    - [0.11, 1.50]
    - [0.22, -1.50]
    - [0.22, -0.75]
    - [0.22, 0.00]
    - [0.22, 0.75]
    - [0.22, 1.50]
