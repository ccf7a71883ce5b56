"""Canonical CDR of the fixed-layout outputs, written in place (no message object per sample).

Every output message vehicle_sim records (odom, imu, wheel_states, tire_states,
applied_inputs, clock, tf) has a fixed layout once its frames are chosen: the frame ids,
joint names, covariances and sequence lengths never change, only the float64 values and the
stamp do. So each key gets one template: the canonical CDR (msg_adapters.cdr.canonical) of
its preallocated message, and the byte offsets of its stamp and of every value of
``values(key, out, t_ns)`` (outputs.LAYOUTS order). Encoding a sample writes the values and
the stamp into the template and copies it out: the same bytes as
``serialize(fill(key, out, t_ns))`` (test/test_encode.py checks them over many samples), at
a few microseconds instead of an rclpy serialisation plus a rosbags decode and re-encode.

The offsets are found, not hand-computed: the template is built from the message filled with
distinct sentinel values, canonicalised, and each sentinel's 8 bytes located (exactly once).
A layout the finder cannot resolve raises at construction, never writes a wrong byte.
"""
import struct
from functools import lru_cache

import numpy as np

from .cdr import canonical, payload_rows
from .outputs import compile_layout, serialize_raw, stamp_getter, type_name as message_type_name

NS = 1_000_000_000

_STAMP = struct.Struct('<iI')
_SENTINEL_TIME = (0x3A3B3C3D, 0x1A2B3C4D)     # sec, nanosec: an unlikely 8-byte pattern


class CdrTemplate:
    """Canonical CDR bytes of one message with its float64 values and stamp written in place."""

    def __init__(self, msg, layout, stamp, type_name=None):
        """msg: a preallocated rclpy message with its constant fields set; layout: its LAYOUTS
        entry; stamp: getter of its Time field, or None."""
        assign = compile_layout(layout)
        n = assign.size
        sentinels = np.random.default_rng(953763).uniform(1e10, 1e11, n)
        assign(msg, sentinels)
        if stamp is not None:
            t = stamp(msg)
            t.sec, t.nanosec = _SENTINEL_TIME
        self.type_name = type_name or message_type_name(msg)
        raw = canonical(serialize_raw(msg), self.type_name)
        self.value_offsets = np.array([_find_once(raw, struct.pack('<d', v), self.type_name)
                                       for v in sentinels.tolist()], dtype=np.intp)
        self.stamp_offset = (_find_once(raw, _STAMP.pack(*_SENTINEL_TIME), self.type_name)
                             if stamp is not None else None)
        self.size = n
        self.layout = tuple(layout)
        labels = getattr(msg, 'name', None)
        self._labels = list(labels) if isinstance(labels, (list, tuple)) else None
        self._buf = bytearray(raw)
        self._u8 = np.frombuffer(self._buf, dtype=np.uint8)
        self._index = (self.value_offsets[:, None] + np.arange(8)).ravel()
        # CDR aligns a float64 to 8 bytes after the 4-byte encapsulation header: the values
        # are slots of one float64 view of the buffer (a scatter of n numbers, not 8n bytes)
        if np.any((self.value_offsets - 4) % 8):
            raise ValueError(f'{self.type_name}: a float64 field off the CDR alignment')
        self._f8 = np.frombuffer(self._buf, dtype='<f8', offset=4, count=(len(raw) - 4) // 8)
        self._slots = (self.value_offsets - 4) // 8
        # encode_rows: the values as runs of consecutive slots (a message's vectors), one
        # slice assignment each: (first value, first slot, length)
        breaks = np.flatnonzero(np.diff(self._slots) != 1) + 1 if n else np.zeros(0, dtype=np.intp)
        starts = np.concatenate(([0], breaks)).astype(int) if n else []
        ends = np.concatenate((breaks, [n])).astype(int) if n else []
        self._runs = [(a, int(self._slots[a]), b - a) for a, b in zip(starts, ends)]

    def encode(self, values, t_ns=None):
        """bytes of the message holding ``values`` (n float64, layout order) stamped t_ns."""
        if self.size:
            self._f8[self._slots] = values
        if self.stamp_offset is not None:
            t_ns = int(t_ns)
            _STAMP.pack_into(self._buf, self.stamp_offset, t_ns // NS, t_ns % NS)
        return bytes(self._buf)

    def encode_rows(self, values, t_ns=None):
        """encode() of many samples at once: (n, len) uint8, row i the bytes of ``values[i]``
        ((n, size) float64) stamped t_ns[i] ((n,) int64 ns): the template tiled, the values
        written through one float64 view of the rows, the stamps as int32 / uint32 columns."""
        values = np.asarray(values, dtype=np.float64)
        n = len(values) if t_ns is None else len(t_ns)
        rows = np.empty((n, len(self._buf)), dtype=np.uint8)
        rows[:] = self._u8
        if self.size:
            f8 = rows[:, 4:4 + 8 * len(self._f8)].view('<f8')
            for first, slot, length in self._runs:
                f8[:, slot:slot + length] = values[:, first:first + length]
        if self.stamp_offset is not None:
            t_ns = np.asarray(t_ns, dtype=np.int64)
            sec, nanosec = np.divmod(t_ns, NS)
            bad = np.flatnonzero((sec < -2 ** 31) | (sec >= 2 ** 31))
            if len(bad):                # beyond builtin_interfaces/Time: refused as encode() does
                self.encode(values[bad[0]], int(t_ns[bad[0]]))
            at = self.stamp_offset
            rows[:, at:at + 4].view('<i4')[:, 0] = sec
            rows[:, at + 4:at + 8].view('<u4')[:, 0] = nanosec
        return rows

    def columns(self):
        """[(path, value indices, is_quaternion)] naming the values as
        vehicle_sim.replay.signals.flatten names a message's fields: 'pose.pose.position.x',
        a quaternion as its 4 values under its own path, 'position[<name>]' for a sequence
        matched by a JointState ``name`` list (else 'position[i]')."""
        result, i = [], 0
        for path, fields in self.layout:
            if isinstance(fields, int):
                labels = (self._labels if self._labels is not None and len(self._labels) == fields
                          and not path.endswith('name') else range(fields))
                result.extend((f'{path}[{label}]', [i + j], False) for j, label in enumerate(labels))
                i += fields
            elif tuple(fields) == ('x', 'y', 'z', 'w'):
                result.append((path, list(range(i, i + 4)), True))
                i += 4
            else:
                result.extend((f'{path}.{name}', [i + j], False) for j, name in enumerate(fields))
                i += len(fields)
        return result

    def decode(self, payloads):
        """(values (n, size) float64, stamps (n,) int64 ns or None) of CDR payloads that are
        this template with other values and stamps written in (all of them bytewise: the
        same length and the same bytes everywhere else); None if any payload is not."""
        rows = payload_rows(payloads, len(self._buf))     # a PayloadColumn, or a list of bytes
        if rows is None:
            return None
        template = self._u8
        if not all((rows[:, a:b] == template[a:b]).all() for a, b in self._fixed_runs()):
            return None
        width = (rows.shape[1] - 4) // 8 * 8         # the values as slots of a float64 view,
        values = rows[:, 4:4 + width].view('<f8')[:, self._slots]   # as encode() writes them
        stamps = None
        if self.stamp_offset is not None:
            at = self.stamp_offset
            raw = np.ascontiguousarray(rows[:, at:at + 8])
            sec = raw[:, 0:4].copy().view('<i4').astype(np.int64).ravel()
            nsec = raw[:, 4:8].copy().view('<u4').astype(np.int64).ravel()
            stamps = sec * NS + nsec
        return values, stamps

    def _fixed_runs(self):
        """[(start, end)] of the byte runs that are the same in every payload of this layout
        (compared as slices: a gather of the fixed bytes cost more than the comparison)."""
        variable = np.zeros(len(self._buf) + 2, dtype=bool)
        variable[[0, -1]] = True
        variable[self._index + 1] = True
        if self.stamp_offset is not None:
            variable[self.stamp_offset + 1:self.stamp_offset + 9] = True
        edges = np.flatnonzero(np.diff(variable))          # where a fixed run starts or ends
        return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _find_once(raw, pattern, type_name):
    at = raw.find(pattern)
    if at < 0 or raw.find(pattern, at + 1) >= 0:
        raise ValueError(f'{type_name}: cannot locate a field in its CDR template')
    return at


class OutputEncoder:
    """encode(key, out, t_ns) -> canonical CDR bytes, for the keys of one or more message
    sources (OutputMessages; msg_adapters.tf.TransformMessages for 'tf'), each of which
    provides layouts, stamps, message(key) and values(key, out, t_ns). The sources' state
    (the backward differences of wheel_states) advances with every encode; reset() resets it.
    The sources' messages are the templates' origin: do not also publish them."""

    def __init__(self, *sources):
        if not sources:
            from .outputs import OutputMessages
            sources = (OutputMessages(),)
        self._sources = sources
        self._templates = {}
        for source in sources:
            for key, layout in source.layouts.items():
                self._templates[key] = (CdrTemplate(source.message(key), layout,
                                                    stamp_getter(key, source.stamps)),
                                        source.values)
        self._applied = self._templates['applied_inputs'][0] if 'applied_inputs' in self._templates else None
        self._applied_last = self._applied_bytes = None

    def keys(self):
        return tuple(self._templates)

    def template(self, key):
        return self._templates[key][0]

    def encode(self, key, out, t_ns):
        template, values = self._templates[key]
        return template.encode(values(key, out, t_ns), t_ns)

    def values_function(self, key):
        """values(key, out, t_ns) -> the float64 values encode() writes for ``key`` (its layout
        order) from ModelOutputs ``out``; a call advances the source's state as encode() does."""
        return self._templates[key][1]

    def encode_applied(self, steering_wheel_angle, throttle, brake):
        """applied_inputs bytes for these three values (unstamped)."""
        return self._applied.encode((steering_wheel_angle, throttle, brake))

    def applied_of(self, out):
        """applied_inputs bytes of the inputs ModelOutputs ``out`` says its step used (the
        message is unstamped: the same values give the same bytes, kept from the last call)."""
        return self.applied_bytes((float(out.applied_steering_wheel_angle), float(out.applied_throttle),
                                   float(out.applied_brake)))

    def applied_bytes(self, used):
        """applied_of for the inputs ``used`` (a tuple of three floats): the bytes kept from
        the last call while the values compare equal (so 0.0 after -0.0 keeps -0.0's bytes)."""
        if used != self._applied_last:
            self._applied_last, self._applied_bytes = used, self.encode_applied(*used)
        return self._applied_bytes

    def applied_rows(self, used):
        """applied_bytes for every row of ``used`` ((n, 3) float64, in step order) at once:
        (payload table (m, len) uint8, row of the table per sample (n,)); one encoding per
        run of rows that compare equal, the first run keeping the bytes of the last call's
        values if it equals them (the cache is the one applied_bytes keeps)."""
        used = np.asarray(used, dtype=np.float64)
        if not len(used):
            return np.empty((0, len(self._applied._buf)), dtype=np.uint8), np.zeros(0, dtype=np.intp)
        change = np.empty(len(used), dtype=bool)
        change[0] = tuple(used[0].tolist()) != self._applied_last
        change[1:] = np.any(used[1:] != used[:-1], axis=1)
        firsts = np.flatnonzero(change)
        run = np.cumsum(change) - 1          # row of the table; -1: the cached bytes
        table = self._applied.encode_rows(used[firsts])
        if not change[0]:
            cached = np.frombuffer(self._applied_bytes, dtype=np.uint8)[None]
            table, run = np.concatenate((cached, table)), run + 1
        if len(firsts):
            self._applied_last = tuple(used[firsts[-1]].tolist())
        self._applied_bytes = table[-1].tobytes()
        return table, run

    def reset(self):
        for source in self._sources:
            source.reset()

    def restart(self):
        """As just built: reset() and no applied-inputs bytes kept from an earlier call (a
        replay worker reuses one encoder for bag after bag; each bag's bytes must be those of
        a fresh process)."""
        self.reset()
        self._applied_last = self._applied_bytes = None


@lru_cache(maxsize=None)
def default_template(key):
    """The CdrTemplate of output key ``key`` with the default frames (shared: for decode())."""
    return OutputEncoder().template(key)
