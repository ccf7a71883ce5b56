"""Canonical CDR bytes for recordings.

rclpy's serializer (Fast-CDR) leaves alignment padding bytes uninitialised and
appends up to 8 bytes of trailing padding after an empty 8-byte sequence, so the
same message can serialise to different bytes in two processes, and strict
readers (rosbags) refuse the trailing padding. Recordings must be bit-identical
run to run (SPEC 5), so everything written to a bag goes through ``canonical``:
decoded and re-encoded by rosbags' ROS 2 Jazzy typestore, which writes zero
padding and the exact size. The node still publishes the rclpy message itself.
"""

from __future__ import annotations

import struct
from functools import lru_cache


# Interface packages of a Jazzy install that rosbags' Jazzy typestore does not know; their
# definitions come from the same .msg files the venv's packages are built from (interfaces/).
EXTRA_PACKAGES = ('ackermann_msgs', 'autoware_control_msgs')


def _msg_dirs(pkg):
    """Candidate msg/ directories of an interface package: the source tree's interfaces/,
    this prefix's share/ (make setup, plain pip), the ament index (a colcon/apt install)."""
    import os
    import sys
    from pathlib import Path
    yield Path(__file__).resolve().parent.parent / 'interfaces' / pkg / 'msg'
    yield Path(sys.prefix) / 'share' / pkg / 'msg'
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            yield Path(prefix) / 'share' / pkg / 'msg'


@lru_cache(maxsize=1)
def extra_types():
    """{type name: definition} of EXTRA_PACKAGES, parsed from their .msg files (first
    directory found per package; a package found nowhere is left out)."""
    from rosbags.typesys import get_types_from_msg
    types = {}
    for pkg in EXTRA_PACKAGES:
        for d in _msg_dirs(pkg):
            files = sorted(d.glob('*.msg')) if d.is_dir() else []
            for f in files:
                types.update(get_types_from_msg(f.read_text(encoding='utf-8'), f'{pkg}/msg/{f.stem}'))
            if files:
                break
    return types


def register_extra_types(store):
    """Add extra_types() a typestore lacks; returns the store."""
    missing = {k: v for k, v in extra_types().items() if k not in store.fielddefs}
    if missing:
        store.register(missing)
    return store


def jazzy_typestore():
    """A new rosbags ROS 2 Jazzy typestore that also knows EXTRA_PACKAGES."""
    from rosbags.typesys import Stores, get_typestore
    return register_extra_types(get_typestore(Stores.ROS2_JAZZY))


@lru_cache(maxsize=1)
def typestore():
    return jazzy_typestore()


def deserialize_lenient(raw: bytes, type_name: str, store=None):
    """rosbags deserialize_cdr that also accepts Fast-CDR's 4/8 bytes of trailing padding."""
    from rosbags.serde import SerdeError
    store = store or typestore()
    try:
        return store.deserialize_cdr(raw, type_name)
    except SerdeError as err:
        if "size mismatch" not in str(err):
            raise
        for cut in (4, 8):
            try:
                return store.deserialize_cdr(raw[:len(raw) - cut], type_name)
            except SerdeError:
                continue
        raise


def canonical(raw: bytes, type_name: str) -> bytes:
    """The same message as zero-padded, exact-size CDR."""
    store = typestore()
    return bytes(store.serialize_cdr(deserialize_lenient(raw, type_name, store), type_name))


def string_message(text: str) -> bytes:
    """std_msgs/String as canonical CDR (bag-only event records)."""
    store = typestore()
    return bytes(store.serialize_cdr(store.types['std_msgs/msg/String'](data=text), 'std_msgs/msg/String'))


_FLOAT64 = struct.Struct('<4sd')
_CDR_LE = b'\x00\x01\x00\x00'       # encapsulation header: CDR, little endian


def float64_message(value) -> bytes:
    """std_msgs/Float64 as canonical CDR (the header and one aligned double)."""
    return _FLOAT64.pack(_CDR_LE, float(value))


class PayloadColumn:
    """The serialized payloads of one topic as one uint8 buffer and offsets (n + 1, int64),
    not a bytes object per message: what a bag reader collects, and what the array decoders
    (ScalarPayloads, encode.CdrTemplate.decode) and byte-for-byte comparisons take whole.
    A sequence of bytes where one message is looked at (``column[i]``, iteration)."""

    __slots__ = ('buffer', 'offsets')

    def __init__(self, buffer, offsets):
        self.buffer, self.offsets = buffer, offsets

    @classmethod
    def of(cls, payloads):
        """The column of a list of payloads (bytes-like)."""
        import numpy as np
        offsets = np.zeros(len(payloads) + 1, dtype=np.int64)
        np.cumsum([len(p) for p in payloads], out=offsets[1:])
        return cls(np.frombuffer(b''.join(payloads), dtype=np.uint8), offsets)

    def __len__(self):
        return len(self.offsets) - 1

    def __getitem__(self, i):
        i = range(len(self))[i]
        return self.buffer[self.offsets[i]:self.offsets[i + 1]].tobytes()

    def __iter__(self):
        buffer, bounds = self.buffer, self.offsets.tolist()
        return (buffer[a:b].tobytes() for a, b in zip(bounds, bounds[1:]))

    def rows(self, size=None):
        """(n, size) uint8 view of the payloads if every one is ``size`` bytes long (any one
        size if None), else None."""
        import numpy as np
        n, offsets = len(self), self.offsets
        if n == 0:
            return None
        if size is None:
            size = int(offsets[1] - offsets[0])
        if offsets[0] != 0 or not np.all(np.diff(offsets) == size):
            return None
        return self.buffer[:n * size].reshape(n, size)


def payload_rows(payloads, size):
    """(n, size) uint8 array of ``payloads`` (a PayloadColumn, or a list of bytes) if there
    is at least one and every one is ``size`` bytes long, else None."""
    if isinstance(payloads, PayloadColumn):
        return payloads.rows(size)
    import numpy as np
    if not payloads or any(len(p) != size for p in payloads):
        return None
    return np.frombuffer(b''.join(payloads), dtype=np.uint8).reshape(len(payloads), size)


class ScalarPayloads:
    """std_msgs Float64 / Float32 payloads decoded straight to an array, for replaying
    command topics without a message object per sample. ``decode(payloads)`` (the interface
    of encode.CdrTemplate.decode, for replay.reader) gives (values (n, 1) float64, None)
    when every payload is the plain little-endian CDR of one such message (header, value,
    nothing else: what rclpy, rosbags and float64_message write), else None (the caller
    deserializes them one by one)."""

    _VALUE = {'std_msgs/msg/Float64': ('<f8', 8), 'std_msgs/msg/Float32': ('<f4', 4)}

    def __init__(self, type_name):
        self.type_name = type_name
        self._dtype, width = self._VALUE[type_name]
        self._size = len(_CDR_LE) + width

    def decode(self, payloads):
        """payloads: a PayloadColumn or a list of bytes."""
        import numpy as np
        rows = payload_rows(payloads, self._size)
        if rows is None:
            return None
        if not np.array_equal(rows[:, :4], np.broadcast_to(np.frombuffer(_CDR_LE, np.uint8), (len(rows), 4))):
            return None
        values = np.ascontiguousarray(rows[:, 4:]).view(self._dtype).astype(np.float64)
        return values.reshape(len(rows), 1), None


class Scalar:
    """A std_msgs Float64/Float32 as the command adapters read it (``data``)."""

    __slots__ = ('data',)

    def __init__(self, data):
        self.data = data
