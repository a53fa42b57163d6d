"""Road profiles under the tyre (no ROS here): deterministic shapes and ISO 8608 random roads.

Every profile has ``sample(t) -> (height [m], height_rate [m/s])``, vectorised over numpy t;
only ``road_node`` imports rclpy.
"""

from road_profile.iso8608 import ISO8608Road
from road_profile.profiles import CosineBump, FlatRoad, RoadProfile, SineRoad, StepRoad
from road_profile.registry import PROFILES, make_profile

__all__ = [
    "PROFILES",
    "CosineBump",
    "FlatRoad",
    "ISO8608Road",
    "RoadProfile",
    "SineRoad",
    "StepRoad",
    "make_profile",
]
