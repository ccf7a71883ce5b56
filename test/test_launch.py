"""launch/vehicle_sim.launch.py: its arguments, and (where the ROS 2 launch packages and
robot_state_publisher are installed, i.e. a Jazzy install) a real `ros2 launch` of it."""
import ast
import importlib.util
import os
import shutil
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
LAUNCH_FILE = REPO / 'launch' / 'vehicle_sim.launch.py'
ARGUMENTS = {'vehicle', 'record', 'use_sim_time', 'namespace', 'params_file'}


def _declared_arguments():
    tree = ast.parse(LAUNCH_FILE.read_text(), str(LAUNCH_FILE))
    return {call.args[0].value for call in ast.walk(tree)
            if isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'DeclareLaunchArgument'}


def test_launch_file_compiles_and_declares_its_arguments():
    compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), 'exec')
    assert _declared_arguments() == ARGUMENTS
    source = LAUNCH_FILE.read_text()
    assert "executable='vehicle_sim_node'" in source and "executable='robot_state_publisher'" in source


def _launch_missing():
    for module in ('launch.actions', 'launch_ros.actions'):   # (the repo's launch/ is no package)
        try:
            found = importlib.util.find_spec(module) is not None
        except ImportError:
            found = False
        if not found:
            return f'the ROS 2 launch packages are not importable ({module}): no Jazzy install here'
    if shutil.which('ros2') is None:
        return 'the ros2 command is not installed'
    try:
        from ament_index_python.packages import get_package_prefix
        get_package_prefix('robot_state_publisher')
    except Exception as exc:
        return f'robot_state_publisher is not installed ({exc})'
    return None


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.skipif(_launch_missing() is not None, reason=str(_launch_missing()))
def test_ros2_launch_brings_up_the_plant_and_its_robot_model(ros_context, tmp_path):
    """`ros2 launch` of the file: within 30 s /tf carries the plant's odom -> base_link and
    robot_state_publisher's base_link -> wheel transforms (driven by wheel_states), and the
    robot description is latched under the namespace."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    namespace = f'launch_{uuid.uuid4().hex[:6]}'
    proc = subprocess.Popen(['ros2', 'launch', str(LAUNCH_FILE), f'namespace:={namespace}',
                             'use_sim_time:=true'],
                            stdout=open(tmp_path / 'launch.log', 'w'), stderr=subprocess.STDOUT,
                            start_new_session=True, env=dict(os.environ))
    node = Node('vehicle_sim_launch_test', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    pairs, descriptions = set(), []
    try:
        node.create_subscription(TFMessage, '/tf', lambda m: pairs.update(
            (t.header.frame_id, t.child_frame_id) for t in m.transforms), 100)
        node.create_subscription(String, f'/{namespace}/robot_description', descriptions.append,
                                 QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        wanted = {('odom', 'base_link'), ('base_link', 'front_left_suspension_link'),
                  ('front_left_steer_link', 'front_left_wheel_link')}
        deadline = time.monotonic() + 30.0
        while not (wanted <= pairs and descriptions) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            assert proc.poll() is None, (tmp_path / 'launch.log').read_text()
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert wanted <= pairs, f'missing on /tf: {wanted - pairs}'
    assert descriptions and '<robot name="sedan_macpherson">' in descriptions[0].data
