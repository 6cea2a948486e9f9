# The obstacle-avoidance task's world (config/tasks/obstacle.yaml): one fixed cylinder half-way between the start and the waypoint
# line y = 1, on the straight line to the central waypoint (0, 1). The paper fixes one
# obstacle but gives neither its place nor its size; it reports that the behavior policy,
# trained without it, almost always hits it. A 0.2 m radius does that here: the censored
# behavior policy collides in 68% of 100 episodes with argmax actions and 76% sampled (0.1 m:
# 45% / 60%; 0.15 m: 56% / 69%), since every waypoint with |x_w| < ~0.6 puts the cylinder on
# its straight path.
# Frame rule: obstacles are written in the odom frame of a robot starting at start_pose below
# (the origin facing +x: the paper's frame, Gazebo's spawn). What counts is their place
# relative to the robot's start: a sim that starts the robot elsewhere moves them with the
# start, so the cylinder is always 0.5 m to the left of the starting robot.
name: paper_obstacle
description: One fixed cylinder of radius 0.2 m, 0.5 m to the left of the start.
start_pose: [0.0, 0.0, 0.0]
obstacles:
  - type: cylinder
    position: [0.0, 0.5]       # x, y [m] of the axis (0.5 m to the left of the start pose)
    radius: 0.20               # m
    height: 0.50               # m
