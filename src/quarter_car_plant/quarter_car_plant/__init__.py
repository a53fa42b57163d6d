"""Quarter-car with a hydraulic actuator and a servovalve: the 6-state plant (no ROS here).

The modules of this package are plain numpy/Python; only ``plant_node`` imports rclpy.
"""

from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import PlantOutputs, outputs, state_derivative
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant

__all__ = [
    "PlantDivergedError",
    "PlantOutputs",
    "PlantParameters",
    "QuarterCarPlant",
    "outputs",
    "state_derivative",
]
