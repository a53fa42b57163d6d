"""The rig's bags: rosbag2 MCAP as ``ros2 bag`` writes it, one module per concept (``definitions``,
``qos``, ``metadata``, ``writer``, ``reader``, ``repair``, ``fingerprint``; ``bag_format`` re-exports
them as the stable import), playback plans, the recorded road; the recorder and player nodes."""
