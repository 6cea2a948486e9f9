# Empty world: a flat ground plane, no obstacles.
name: empty
description: Flat floor, no obstacles.
start_pose: [0.0, 0.0, 1.5707963267948966]   # x [m], y [m], yaw [rad]: origin, heading +y
obstacles: []
