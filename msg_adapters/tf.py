"""ModelOutputs -> /tf, fixed frames -> /tf_static (tf2_msgs/TFMessage, REP-105).

- /tf: one TransformStamped odom -> base_link, the same pose and the same stamp as the odom
  message of that step (fill_odom and fill_tf read the same ModelOutputs fields; give them
  the same t_ns). base_link is the sprung-mass CG with design-frame axes (docs/NODE.md).
  Preallocated and refilled in place, like OutputMessages.
- /tf_static: one TransformStamped per fixed frame (vehicle_sim.robot_description.
  fixed_frames: base_link -> imu_link, rear_axle), published once, latched (topics and QoS:
  vehicle_sim.recording.topics.GRAPH_TOPICS).

tf2_msgs is not in the PyPI wheels: a venv gets it from `make setup` (interfaces/), a Jazzy
install from apt. This module imports it; outputs.py does not, so the rest works without it.
"""
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from .names import BASE_FRAME, ODOM_FRAME
import numpy as np

from .outputs import sample_buffer, compile_layout, set_stamp

# numeric layout and stamp of the /tf message (as outputs.LAYOUTS / STAMPS)
LAYOUTS = {'tf': (('transforms.0.transform.translation', 'xyz'),
                  ('transforms.0.transform.rotation', 'xyzw'))}
STAMPS = {'tf': 'transforms.0.header.stamp'}


class TransformMessages:
    """The preallocated /tf message of the plant's pose: odom -> base_link."""

    layouts, stamps = LAYOUTS, STAMPS

    def __init__(self, odom_frame=ODOM_FRAME, base_frame=BASE_FRAME):
        self._odom_to_base = TransformStamped()
        self._odom_to_base.header.frame_id = odom_frame
        self._odom_to_base.child_frame_id = base_frame
        self.tf = TFMessage(transforms=[self._odom_to_base])
        self._v = np.zeros(7)
        self._assign = compile_layout(LAYOUTS['tf'])

    def message(self, key='tf'):
        return self.tf

    def values(self, key, out, t_ns=None):
        """translation xyz, rotation xyzw (LAYOUTS['tf'] order) of ModelOutputs ``out``."""
        v = sample_buffer(self._v, out.position)        # one sample, or a row per sample
        v[..., 0:3], v[..., 3:7] = out.position, out.orientation
        return v

    def reset(self):
        pass

    def fill_tf(self, out, t_ns):
        """Refill and return the TFMessage for ModelOutputs `out` stamped t_ns (integer ns)."""
        set_stamp(self._odom_to_base.header.stamp, t_ns)
        return self._assign(self.tf, self.values('tf', out, t_ns))


def static_tf_message(fixed_frames, t_ns):
    """TFMessage for /tf_static from FixedFrame-like items (.parent, .child, .translation xyz m,
    .rotation quaternion xyzw), stamped t_ns (the sim time at start-up)."""
    msg = TFMessage()
    for frame in fixed_frames:
        ts = TransformStamped()
        set_stamp(ts.header.stamp, t_ns)
        ts.header.frame_id, ts.child_frame_id = frame.parent, frame.child
        tr, ro = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = (float(v) for v in frame.translation)
        ro.x, ro.y, ro.z, ro.w = (float(v) for v in frame.rotation)
        msg.transforms.append(ts)
    return msg
