"""vehicle_sim_node: the live ROS 2 node (SPEC section 4; docs/NODE.md).

- shell.py        VehicleSimNode, main(): the rclpy shell (subscriptions -> adapters -> Plant;
                  the Stepper drives it; publishers, services, diagnostics)
- params.py       the parameter table -> declarations, Settings, the docs table (no rclpy)
- scheduling.py   the stepping thread's scheduling, gc/GIL tuning (no rclpy)
- factory.py      model_factory: how the model is built (no rclpy)
- services.py     ~/reset coalesced in the stepping thread; bounded service queues
- graph_check.py  publishers of another type on the command topics
- live_bench.py   `vehicle-sim bench --live`: the node in real time, measured

`python -m vehicle_sim.node` runs the node. VehicleSimNode and main are imported on first
use, so the ROS-free parts (factory, params) load without rclpy.
"""
from .factory import default_model_factory, load_factory  # noqa: F401

_SHELL = ('VehicleSimNode', 'main', 'NODE_NAME', 'DEFAULT_NAMESPACE')


def __getattr__(name):
    if name in _SHELL:
        from . import shell
        return getattr(shell, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
