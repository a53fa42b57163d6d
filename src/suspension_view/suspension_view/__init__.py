"""The rig's live view: a Foxglove WebSocket server (foxglove-sdk) for the running graph
(``view_node``) and for recorded bags (``live_view``, used by ``rig view``). Its own package so
that foxglove-sdk stays optional on a ROS install: only ``--view`` and ``rig view`` import it."""
