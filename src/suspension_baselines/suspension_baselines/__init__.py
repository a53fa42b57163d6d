"""The classic baselines of active suspension as law plugins: skyhook and LQR.

Found by ``suspension_controllers.registry`` through the entry-point group
``suspension_controllers.laws`` (see setup.py); this package uses the law API only.
"""
