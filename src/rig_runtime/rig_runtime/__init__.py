"""The runtime every rig node shares (no executables).

``ros_runtime``: RigNode, start_rclpy, main_for, process tuning, stack dumps (the one rclpy
helper outside a node module); ``node_parameters``: ParamSpec tables and their checks (pure);
``rig_topics``: the rig's topic names and types; ``run_identity``: run ids, foreign traffic.
"""
