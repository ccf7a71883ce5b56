"""The vehicle model (physics only: no ROS imports anywhere below this package)."""

from .config import VehicleConfigError, list_vehicles, load_vehicle_config
from .integrators import INTEGRATORS
from .outputs import CORNER_NAMES, ModelOutputs
from .road import road_from_spec
from .vehicle import ModelDiverged, VehicleModel

__all__ = ["VehicleModel", "ModelDiverged", "ModelOutputs", "CORNER_NAMES", "INTEGRATORS",
           "load_vehicle_config", "list_vehicles", "VehicleConfigError", "road_from_spec"]
