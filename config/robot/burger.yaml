# TurtleBot3 Burger: geometry, limits and sensor facts (ROBOTIS e-Manual, turtlebot3_description,
# turtlebot3_gazebo). Read by turtlebot_sim.types.load_robot_config; units SI (m, s, rad, kg).
burger:
  wheel_radius: 0.033            # m
  wheel_separation: 0.160        # m, between wheel contact centres
  max_linear_velocity: 0.22      # m/s (ROBOTIS spec)
  max_angular_velocity: 2.84     # rad/s (ROBOTIS spec)
  # Acceleration limits applied to the commanded (v, omega) inside the physics sim. The real
  # OpenCR firmware ramps the Dynamixel profile; these keep a 0.1 s control period responsive.
  max_linear_acceleration: 2.0   # m/s^2
  max_angular_acceleration: 12.0 # rad/s^2
  max_wheel_torque: 1.4          # N m, XL430-W250 stall torque at 12 V
  # rad/s; 2.84 rad/s on the spot needs 2.84 * 0.08 / 0.033 = 6.88. A (v, omega) needing more
  # is scaled down as a whole (curvature kept): like the real robot, v = 0.22 and omega = 2.84
  # cannot both be reached at once.
  max_wheel_velocity: 6.9
  footprint_radius: 0.105        # m, circle that contains the base (kinematic collisions)
  base_mass: 0.8257              # kg (turtlebot3_burger.urdf base_link)
  base_footprint_to_base_link_z: 0.010   # m
  base_scan_offset: [-0.032, 0.0, 0.172] # m, base_scan origin in base_link
  lidar:
    num_beams: 360               # beam i at i degrees CCW from base_scan +x
    range_min: 0.12              # m
    range_max: 3.5               # m
    noise_std: 0.01              # m, Gaussian, as in ROBOTIS's Gazebo model
    rate: 5.0                    # Hz (realtime mode)
