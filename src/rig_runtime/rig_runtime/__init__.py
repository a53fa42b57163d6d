"""The runtime every rig node shares (no executables).

``ros_runtime``: RigNode, start_rclpy, main_for, process tuning, stack dumps (the one rclpy
helper outside a node module); ``node_parameters``: ParamSpec tables (``parameter_schema.spec``)
and their checks (pure); ``common_parameters``: the rows several node tables share, declared
once; ``rig_topics``: the rig's topic names and types (the only place they are spelled);
``run_identity``: run ids, foreign traffic.
"""
