rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    demo_recorder.topics: /deploy_32051/odom,/deploy_32051/cmd_vel
  duration:
    nanoseconds: 28596849483
  files:
  - duration:
      nanoseconds: 28596849483
    message_count: 1050
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1798198165654279107
  message_count: 1050
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798198165654279107
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 253
    topic_metadata:
      name: /deploy_32051/cmd_vel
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
  - message_count: 797
    topic_metadata:
      name: /deploy_32051/odom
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
  version: 9
