rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 180023
  topics_with_message_count:
    - topic_metadata:
        name: /plant/state
        type: suspension_interfaces/msg/PlantState
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_f6802a9176232e2cbdab5f5de2ab8e0c3e53a5d4819acea6085363607f32e7be
      message_count: 30008
    - topic_metadata:
        name: /clock
        type: rosgraph_msgs/msg/Clock
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
      message_count: 30001
    - topic_metadata:
        name: /controller/command
        type: suspension_interfaces/msg/ValveCommand
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_0c0e8077e858a2c122e8460eb03b6666319512fc7a1b02c7fe4fc1bf983c23ef
      message_count: 30006
    - topic_metadata:
        name: /controller/status
        type: suspension_interfaces/msg/ControllerStatus
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_c94e36864e4a905428c74dd6dde4770070709870e257e3c761d69efb96e77248
      message_count: 30001
    - topic_metadata:
        name: /road
        type: suspension_interfaces/msg/RoadSample
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_e032ff007be063b1a6c1ed9304c23942f769081da80fd727ca2e6a747c61d42e
      message_count: 30005
    - topic_metadata:
        name: /plant/timing
        type: suspension_interfaces/msg/RigTiming
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_e082e9d3a7253ed2a5519a3520c6b6f9f5e84e7f2923498182274498577348f6
      message_count: 30001
    - topic_metadata:
        name: /rig/verdict
        type: suspension_interfaces/msg/RunVerdict
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: transient_local
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_9e83481c4e167d3e1c11df256bb6501c1864449a703deb95861d3ceeb2353800
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - adaptive_ii_0.mcap
  files:
    - path: adaptive_ii_0.mcap
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 3000000000
      message_count: 180023
  custom_data:
    rig.verdict: valid
    rig.verdict_reasons: "[]"
    rig.run_id: run-e9106f7d0328
    scenario: paper_case4_adaptive_high
    theta_true: "15125250000.0"
    settle_reference: "0.75"
    travel_limit: "0.08"
    spool_limit: "0.01"
    controller: adaptive_ii
    run_wall_time: "180.23449076699944"
    run_steps_per_second: "185.5560682332147"
    run_late_commands: "0"
    run_rejected_commands: "0"
    run_fallback_steps: "0"
  ros_distro: jazzy
