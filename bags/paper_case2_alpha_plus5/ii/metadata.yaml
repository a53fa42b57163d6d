rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 180006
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
        type_description_hash: RIHS01_5808bed84c642cfe76238d9630a8ab86793064b8b740a3fc755dcc9cbb8a330f
      message_count: 30001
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
        type_description_hash: RIHS01_729c4ca244f52deb094b66869595b258d582583385e70b7fcc58b8f27f6326d9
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
        type_description_hash: RIHS01_308b1f7c130802407fa1212a324d6c74001e9074d4d3327eba81f5a203579d43
      message_count: 30001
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
        type_description_hash: RIHS01_b7a9ff38621faa95bb0554d0ac1737eb17bd330a063fc2805663258eda915a78
      message_count: 30001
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
        type_description_hash: RIHS01_d1ba85febec30352870b5292e64fb3efa5a501cd90de5af5014b0b2bcd8268ab
      message_count: 30001
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - ii_0.mcap
  files:
    - path: ii_0.mcap
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 3000000000
      message_count: 180006
  custom_data:
    scenario: paper_case2_alpha_plus5
    theta_true: "15881512500.0"
    settle_reference: "0.75"
    travel_limit: "0.08"
    spool_limit: "0.01"
    controller: ii
    run_wall_time: "26.66446144100064"
    run_steps_per_second: "1375.0099493714538"
    run_late_commands: "0"
    run_rejected_commands: "0"
    run_fallback_steps: "0"
  ros_distro: jazzy
