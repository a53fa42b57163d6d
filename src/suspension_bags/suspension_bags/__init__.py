"""The rig's bags: rosbag2 MCAP as ``ros2 bag`` writes it (``bag_format``: write, read, repair),
playback plans, the recorded road; the recorder and player nodes."""
