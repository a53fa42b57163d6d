"""The rig's offline side (no rclpy): simulator, batch, metrics, the paper's cases and claims,
studies, campaigns on Dask, figures and tables."""
