# The obstacle-avoidance world: one fixed cylinder half-way between the start (origin, heading
# +y) and the waypoint line y = 1 (the paper fixes one obstacle but does not give its place).
name: obstacle
description: One fixed cylinder of radius 0.1 m at (0, 0.5), between the start and the waypoints.
start_pose: [0.0, 0.0, 1.5707963267948966]
obstacles:
  - type: cylinder
    position: [0.0, 0.5]       # x, y [m] of the axis
    radius: 0.10               # m
    height: 0.50               # m
