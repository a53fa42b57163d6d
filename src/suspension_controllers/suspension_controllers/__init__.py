"""Active-suspension control laws: backstepping, I&I, adaptive I&I, tuning-function backstepping.

Pure core (numpy, no ROS). ``registry.make_controller(name, plant_params, gain_set)`` builds a
law; laws run on floats (one plant) or on numpy arrays (a batch). See docs/controllers.md.
"""

from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.gains import GAIN_SETS
from suspension_controllers.registry import CONTROLLERS, gain_parameters, make_controller, make_gains

__all__ = [
    "CONTROLLERS",
    "GAIN_SETS",
    "Controller",
    "LawEvaluation",
    "gain_parameters",
    "make_controller",
    "make_gains",
]
