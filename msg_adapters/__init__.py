"""msg_adapters: ROS message <-> vehicle_sim model inputs/outputs.

inputs.py (no ROS imports, duck-typed): CommandInputs, JoyMapping.
outputs.py (rclpy message classes): OutputMessages, serialize, diagnostics_message.
Import the submodules explicitly; this package imports nothing so inputs stay ROS-free.
"""
