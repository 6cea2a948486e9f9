rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    demo_recorder.topics: 
      /demo_32051_86299/odom,/demo_32051_86299/cmd_vel,/demo_32051_86299/goal_pose
  duration:
    nanoseconds: 37640514214
  files:
  - duration:
      nanoseconds: 37640514214
    message_count: 7449
    path: waypoint.mcap
    starting_time:
      nanoseconds_since_epoch: 1798197963159068649
  message_count: 7449
  relative_file_paths:
  - waypoint.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798197963159068649
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 3710
    topic_metadata:
      name: /demo_32051_86299/odom
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 61
    topic_metadata:
      name: /demo_32051_86299/goal_pose
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 3678
    topic_metadata:
      name: /demo_32051_86299/cmd_vel
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  version: 9
