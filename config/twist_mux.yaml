# Parameters of twist_mux (apt: ros-jazzy-twist-mux; node name: twist_mux) between the policy
# node and a real TurtleBot3. Started by
#   ros2 launch logo_agent cmd_vel_mux.launch.py        (or policy_robot.launch.py use_twist_mux:=true)
# which also remaps the mux output, cmd_vel_out, to the robot's cmd_vel and starts the zero
# publisher on cmd_vel_idle. By hand:
#   ros2 run twist_mux twist_mux --ros-args --params-file config/twist_mux.yaml -r cmd_vel_out:=cmd_vel
#   ros2 topic pub --rate 10 cmd_vel_idle geometry_msgs/msg/TwistStamped '{header: auto}'
#
# How twist_mux arbitrates: each message on an input is forwarded to cmd_vel_out only if that
# input has the highest priority among the inputs that got a message within their timeout.
# An input that falls silent just loses the arbitration; twist_mux sends nothing of its own,
# and turtlebot3_node keeps executing the last command it got. So the lowest-priority input,
# idle, is a publisher of zero velocity at 10 Hz: whenever neither teleop nor the policy has
# spoken for `timeout` seconds, the zeros get through and the robot stops. After the policy
# node dies without a word (SIGKILL, crash, a lost Wi-Fi link to it), the robot stops within
# the policy timeout plus one idle period: 0.5 + 0.1 s. The other way round, the mux (and
# the zero publisher) exiting with the policy, as on Ctrl-C of one launch, is covered by the
# policy itself: it sends its final zero to the robot's cmd_vel directly (robot_cmd_vel_topic).
# Priorities are compared strictly and start from 0, so every input needs a priority >= 1.
twist_mux:
  ros__parameters:
    # All inputs and the output are geometry_msgs/TwistStamped (what the Jazzy TurtleBot3
    # bringup subscribes). Set explicitly: some twist_mux releases fail to start without it.
    use_stamped: true
    topics:
      teleop:                     # a person: outranks everything while they are sending
        topic: cmd_vel_teleop     # e.g. turtlebot3_teleop teleop_keyboard -r cmd_vel:=cmd_vel_teleop
        timeout: 0.5              # s
        priority: 100
      policy:                     # ros2 run logo_agent policy --ros-args -p cmd_vel_topic:=cmd_vel_policy -p robot_cmd_vel_topic:=cmd_vel
        topic: cmd_vel_policy
        timeout: 0.5              # s: the policy publishes at control_rate (10 Hz)
        priority: 10
      idle:                       # zero velocity, forwarded only when the others are silent
        topic: cmd_vel_idle
        timeout: 0.5              # s
        priority: 1
