"""How the node builds its model (the model_factory parameter); no ROS imports, so the replay
(`--model-factory`) uses the same functions without rclpy."""
from pathlib import Path


def default_model_factory(vehicle, integrator, step, road, initial_speed, initial_pose, tire_model=None):
    """Build the physics model; returns (model, steering_wheel_lock rad). ``tire_model``
    (transient | steady) overrides the vehicle file's."""
    from vehicle_sim.model import VehicleModel, load_vehicle_config, road_from_spec
    cfg = load_vehicle_config(vehicle)
    model = VehicleModel(cfg, integrator=integrator, step=step,
                         road=road_from_spec(road) if road else None,
                         initial_speed=initial_speed, initial_pose=initial_pose, tire_model=tire_model)
    try:
        lock = float(cfg['steering']['steering_wheel_lock'])
    except (KeyError, TypeError, ValueError):
        lock = 8.0
    return model, lock


def load_factory(spec):
    """'package.module:function' or 'path/to/file.py:function' -> the callable."""
    import importlib
    import importlib.util
    target, sep, func = spec.rpartition(':')
    if not sep or not target or not func:
        raise ValueError(f"model_factory {spec!r}: expected 'module:function' or 'file.py:function'")
    if target.endswith('.py'):
        mod_spec = importlib.util.spec_from_file_location(Path(target).stem, target)
        if mod_spec is None:
            raise ValueError(f'model_factory: cannot load {target!r}')
        module = importlib.util.module_from_spec(mod_spec)
        mod_spec.loader.exec_module(module)
    else:
        module = importlib.import_module(target)
    return getattr(module, func)
