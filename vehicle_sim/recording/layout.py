"""MCAP Message records laid out by compiled code (numba, imported on first use by writer.py).

A record is its 31-byte head (opcode 0x05, record length, channel id, sequence 0, log time,
publish time = log time, little-endian) and the payload. The payload goes over with one
memcpy: numba's slice assignment copies byte by byte (~2 ms of a replayed bag's 4.8 MB
against ~0.3 ms). Under NUMBA_DISABLE_JIT=1 the same source runs as Python with a slice
assignment for the copy.
"""
import numba

from ..model.jit import jit, jit_inline
from .writer import _MESSAGE_FIXED as MESSAGE_FIXED, _MESSAGE_OPCODE as MESSAGE_OPCODE

MESSAGE_HEAD = 9 + MESSAGE_FIXED          # opcode and record length, then the fixed fields


if numba.config.DISABLE_JIT:
    def copy_bytes(out, at, data, start, n):
        out[at:at + n] = data.reshape(-1)[start:start + n]
else:
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def copy_bytes(typingctx, out, at, data, start, n):
        """out[at:at + n] = data.reshape(-1)[start:start + n] (uint8 arrays, data
        C-contiguous) as one memcpy."""
        if not (out.dtype == data.dtype == types.uint8):
            return None                      # offsets are in bytes: uint8 arrays only
        def codegen(context, builder, signature, args):
            dst = context.make_array(signature.args[0])(context, builder, args[0])
            src = context.make_array(signature.args[2])(context, builder, args[2])
            cgutils.raw_memcpy(builder, cgutils.gep(builder, dst.data, args[1]),
                               cgutils.gep(builder, src.data, args[3]), args[4], 1)
        return types.void(out, at, data, start, n), codegen


def _put(out, at, value, nbytes):
    """out[at:at + nbytes] = value as a little-endian unsigned integer."""
    for b in range(nbytes):
        out[at + b] = (value >> (8 * b)) & 0xff


def _lay_topic_records_py(out, channel, times, rows, position, record_at, start, stop):
    """The Message records, in ``out``, of one channel's messages among messages
    start..stop-1 of a batch: message j of the channel (log time times[j], payload rows[j])
    is message position[j] of the batch, whose record starts at record_at[position[j]]
    (from the batch's first; out starts at record_at[start])."""
    width = rows.shape[1]
    for j in range(len(position)):
        k = position[j]
        if start <= k < stop:
            at, t = record_at[k] - record_at[start], times[j]
            out[at] = MESSAGE_OPCODE
            _put(out, at + 1, MESSAGE_FIXED + width, 8)
            _put(out, at + 9, channel, 2)
            _put(out, at + 11, 0, 4)
            _put(out, at + 15, t, 8)
            _put(out, at + 23, t, 8)
            copy_bytes(out, at + MESSAGE_HEAD, rows, j * width, width)


_put = jit_inline(_put)
lay_topic_records = jit(_lay_topic_records_py)
