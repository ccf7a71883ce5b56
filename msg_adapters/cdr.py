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


@lru_cache(maxsize=1)
def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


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
