"""Bag writing in a child process, so recording costs the real-time process no CPU and no GIL.

ProcessBagWriter (the caller's side) frames each message into a preallocated byte buffer and
hands the buffer to a pipe with one non-blocking os.write per `pump()` (the node pumps once
per tick). The child (`python -m vehicle_sim.recording.process_writer`, in a process group
of its own so a terminal's Ctrl-C or a signal to the node's process group does not stop it
early; same session, so it shares the node's scheduler autogroup and SCHED_IDLE means idle) re-encodes flagged topics as canonical CDR and writes the rosbag2 MCAP with
recording.writer.BagWriter. Why a process and not a thread: measured with `vehicle-sim bench
--live`, the writer thread's Python work (canonical CDR, mcap records) held the GIL often
enough to make ~7 % of the 2 ms ticks start more than 0.2 ms late (docs/PERFORMANCE.md).

Crash behaviour: the child finishes the bag when its input pipe closes, also when the
node was killed with SIGKILL (only the bytes not yet pumped, at most one tick, are lost);
the child runs under SCHED_IDLE (else nice 19) and flushes a chunk every `flush_period` s of message time (and after
2 * flush_period s of wall time without one), so killing both loses at most that.
Same messages -> same bytes as BagWriter(flush_every_ns=flush_period) (chunking follows
message time), as long as no wall-time flush happens (a paused node).

If the pipe cannot take the data (the child is slower than the stream for longer than
`max_buffer` bytes last), messages are dropped and counted, never waited for.

Wire format on the pipe: frames of struct `<BHqI` (kind, handle, log time ns, payload
length) + payload; kind 0 message, 1 topic (JSON), 2 custom data (JSON). The child answers
on its stdout with JSON lines: one `ready` (or `error`), progress after each flush, one
`closed` with the final counts.
"""
import fcntl
import json
import os
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from vehicle_sim.recording.presets import DEFAULT_STORAGE_PRESET

_FRAME = struct.Struct('<BHqI')
_MESSAGE, _TOPIC, _CUSTOM = 0, 1, 2
_PIPE_SIZE = 1 << 20          # bytes the kernel buffers (Linux default max for unprivileged)
_PACKAGE_PARENT = str(Path(__file__).resolve().parents[2])


class ProcessBagWriter:
    """The rosbag2 MCAP recorder of the node: add_topic/set_custom_data/write/pump/stats/close.

    write() never blocks and never does more than append to a buffer; pump() moves the buffer
    to the child without blocking (write() also pumps once 64 KiB are waiting, for callers
    that never pump). close() sends the rest, waits for the child to finish the bag and
    collects its counts. A lock serializes them: the node writes from the stepping thread and,
    for the ~/pause events, from the executor.
    """

    def __init__(self, path, storage='mcap', flush_period=0.5, storage_preset=DEFAULT_STORAGE_PRESET,
                 max_buffer=16 << 20, nice=19, start_timeout=60.0):
        if storage != 'mcap':
            raise ValueError(f"storage {storage!r} not supported (only 'mcap')")
        self.path = Path(path)
        env = dict(os.environ)
        env['PYTHONPATH'] = _PACKAGE_PARENT + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
        self._proc = subprocess.Popen(
            [sys.executable, '-m', 'vehicle_sim.recording.process_writer', str(self.path),
             '--flush-period', repr(float(flush_period)), '--storage-preset-profile', storage_preset,
             '--nice', str(int(nice))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, process_group=0)
        self._fd = self._proc.stdin.fileno()
        self._out = self._proc.stdout.fileno()
        self.max_buffer = int(max_buffer)
        self._buf = bytearray()
        self._lock = threading.Lock()
        self._topics = []
        self._partial = b''
        self.enqueued = 0
        self.dropped = 0
        self.written = 0
        self.flushes = 0
        self.max_buffer_seen = 0
        self.error = None
        self._closed = False
        self._final = None
        self.child_promoted = False     # normal scheduling while it lags (_keep_up)
        self.promotions = 0
        self._last_reply = time.monotonic()
        self._next_keep_up = 0.0
        # s without a confirmed flush while data waits: the child lags (it flushes every
        # flush_period of message time, and after 2 flush_periods of wall time)
        self.LAG_S = 2.0 * float(flush_period) + 0.2
        ready = self._read_reply(start_timeout)
        if not ready or 'ready' not in ready:
            self._proc.kill()
            self._proc.wait()
            text = (ready or {}).get('error', 'the bag writer process did not start')
            raise {'FileExistsError': FileExistsError, 'ValueError': ValueError}.get(
                (ready or {}).get('type'), OSError)(text)
        for fd in (self._fd, self._out):
            os.set_blocking(fd, False)
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
        except (OSError, AttributeError):
            pass                      # smaller pipe: the buffer absorbs more

    # -- API ------------------------------------------------------------------------------
    def add_topic(self, name, type_name, qos_profiles='', canonicalize=False):
        """Register a topic; returns the handle for write(). ``canonicalize``: the child
        re-encodes this topic's payloads as canonical CDR (msg_adapters.cdr), so the
        real-time side can hand over rclpy's raw bytes."""
        from vehicle_sim.recording.writer import message_definition
        if any(t == name for t in self._topics):
            raise ValueError(f'topic {name!r} already added')
        message_definition(type_name)           # unknown type: ValueError here, not in the child
        self._topics.append(name)
        self._send(_TOPIC, json.dumps({'name': name, 'type': type_name, 'qos': qos_profiles,
                                       'canonicalize': bool(canonicalize)}).encode())
        return len(self._topics)

    def set_custom_data(self, key, value):
        self._send(_CUSTOM, json.dumps({'key': str(key), 'value': str(value)}).encode())

    def write(self, handle, log_time_ns, cdr_bytes):
        """Queue one message; returns False (and counts it) if dropped. Never blocks."""
        with self._lock:
            buf = self._buf
            if self._closed or self.error is not None or len(buf) > self.max_buffer:
                self.dropped += 1
                return False
            buf += _FRAME.pack(_MESSAGE, handle, log_time_ns, len(cdr_bytes))
            buf += cdr_bytes
            self.enqueued += 1
            if len(buf) >= 65536:
                self._pump_locked()
            return True

    KEEP_UP_PERIOD = 0.1      # s between checks that the child keeps up (_keep_up)

    def pump(self):
        """Hand what is buffered to the child, without blocking. Returns bytes still waiting."""
        with self._lock:
            if self._buf:
                self._pump_locked()
            now = time.monotonic()
            if now >= self._next_keep_up and not self._closed:
                self._next_keep_up = now + self.KEEP_UP_PERIOD
                self._keep_up(now)
            return len(self._buf)

    def stats(self):
        self._poll_replies()
        return {'path': str(self.path), 'enqueued': self.enqueued, 'written': self.written,
                'dropped': self.dropped, 'buffered_bytes': len(self._buf),
                'max_buffer_seen': self.max_buffer_seen, 'flushes': self.flushes,
                'promotions': self.promotions,
                'error': self.error or ''}

    def _keep_up(self, now):
        """The child records under SCHED_IDLE, which a machine busy on every core starves: the
        bag would then fall behind without bound (and a SIGKILL of both would lose all of it).
        While data is waiting for the child and it has confirmed no flush for LAG_S (it flushes
        every flush_period of message time), it gets normal scheduling; SCHED_IDLE again once
        it confirms flushes and the backlog is small. Where the OS allows it (root,
        CAP_SYS_NICE, RLIMIT_NICE >= 20: rt.set_normal_scheduling); else it stays idle.
        Called with the lock held, every KEEP_UP_PERIOD s from pump()."""
        from vehicle_sim import rt
        self._poll_replies()
        backlog = len(self._buf) + _pipe_fill(self._fd)
        silent = now - self._last_reply
        try:
            if not self.child_promoted and backlog and silent > self.LAG_S:
                rt.set_normal_scheduling(self._proc.pid)
                self.child_promoted = True
                self.promotions += 1
            elif self.child_promoted and backlog < (64 << 10) and silent < self.LAG_S / 2:
                rt.set_idle_scheduling(self._proc.pid)
                self.child_promoted = False
        except (OSError, AttributeError):
            pass

    def topic_counts(self):
        """{topic: messages written} once closed (the child's count), else {}."""
        return dict((self._final or {}).get('topics', {}))

    def close(self, timeout=60.0):
        """Send the rest, let the child finish the bag, collect its counts. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._promote_child()
            try:
                os.set_blocking(self._fd, True)
                if self._buf and self.error is None:
                    self._write_all()
                    self._buf.clear()
            except OSError as exc:
                self._set_error(f'writer process: {exc}')
            try:
                self._proc.stdin.close()
            except OSError:
                pass
        os.set_blocking(self._out, True)
        deadline = time.monotonic() + timeout
        while self._final is None and time.monotonic() < deadline:
            reply = self._read_reply(deadline - time.monotonic())
            if reply is None:
                break
        # Once the child confirmed the closed bag, its own interpreter exit is no reason to
        # wait (a loaded machine makes that the slow part); it is reaped if it is still there.
        try:
            self._proc.wait(0.2 if self._final is not None else max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            if self._final is None:
                self._proc.kill()
                self._proc.wait()
                self._set_error('writer process did not finish the bag in time (killed)')
        if self._final is None:           # the child died: what it did not confirm is lost
            self._set_error(f'writer process exited ({self._proc.returncode}) without closing the bag')
            self.dropped += self.enqueued - self.written
        self._buf.clear()
        self._proc.stdout.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # -- internals ------------------------------------------------------------------------
    def _promote_child(self):
        """The child records under SCHED_IDLE: it runs only on a CPU nothing else wants. To
        finish the bag now, also when every core is busy (a loaded machine, a test suite in
        parallel), it goes back to normal scheduling first -- allowed to root / CAP_SYS_NICE /
        RLIMIT_NICE >= 20; otherwise it finishes when a CPU is idle (docs/NODE.md)."""
        from vehicle_sim import rt
        try:
            rt.set_normal_scheduling(self._proc.pid)
        except (OSError, AttributeError):
            pass                      # not allowed: it finishes when a CPU is free

    def _send(self, kind, payload):
        with self._lock:
            if self._closed:
                raise ValueError(f'bag {self.path} is closed')
            self._buf += _FRAME.pack(kind, 0, 0, len(payload))
            self._buf += payload
            self._pump_locked()

    def _pump_locked(self):
        buf = self._buf
        if len(buf) > self.max_buffer_seen:
            self.max_buffer_seen = len(buf)
        if self.error is not None:
            return
        try:
            n = os.write(self._fd, buf)
        except BlockingIOError:
            return                    # pipe full: keep it, next pump
        except OSError as exc:        # EPIPE: the child is gone
            self._set_error(f'writer process: {exc}')
            return
        del buf[:n]

    def _write_all(self):
        view = memoryview(self._buf)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        view.release()

    def _set_error(self, text):
        if self.error is None:
            self.error = text

    def _handle_reply(self, reply):
        self._last_reply = time.monotonic()
        if 'written' in reply:
            self.written = int(reply['written'])
            self.flushes = int(reply.get('flushes', self.flushes))
        if reply.get('error') and 'ready' not in reply:
            self.error = self.error or reply['error']
        if 'closed' in reply:
            self._final = reply
            self.dropped += int(reply.get('dropped', 0))

    def _poll_replies(self):
        """Read whatever progress lines the child wrote (non-blocking)."""
        if self._final is not None:
            return
        try:
            data = os.read(self._out, 65536)
        except (BlockingIOError, OSError, ValueError):
            return
        self._consume(data)

    def _consume(self, data):
        lines = (self._partial + data).split(b'\n')
        self._partial = lines.pop()
        last = None
        for line in lines:
            if line.strip():
                try:
                    last = json.loads(line)
                except ValueError:
                    continue
                self._handle_reply(last)
        return last

    def _read_reply(self, timeout):
        """Block (up to timeout) for the next complete reply line; None on EOF/timeout."""
        deadline = time.monotonic() + max(0.0, timeout)
        while True:
            if b'\n' in self._partial:
                return self._consume(b'')
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([self._out], [], [], remaining)[0]:
                return None
            data = os.read(self._out, 65536)
            if not data:
                return self._consume(b'\n') if self._partial else None
            if b'\n' in data:
                return self._consume(data)
            self._partial += data


def _pipe_fill(fd):
    """Bytes waiting in the pipe behind fd (Linux FIONREAD works on either end), 0 if unknown."""
    import array
    import termios
    n = array.array('i', [0])
    try:
        fcntl.ioctl(fd, termios.FIONREAD, n, True)
    except OSError:
        return 0
    return n[0]


# -- the child --------------------------------------------------------------------------------
def _reply(obj):
    """One JSON line to the parent; a parent that is gone (SIGKILL) is no reason to stop."""
    global _PARENT_GONE
    if _PARENT_GONE:
        return
    try:
        sys.stdout.write(json.dumps(obj) + '\n')
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):
        _PARENT_GONE = True
        try:
            sys.stdout = open(os.devnull, 'w')     # the interpreter's exit flush stays quiet
        except OSError:
            pass


_PARENT_GONE = False


class _Child:
    def __init__(self, bag, flush_period):
        from msg_adapters.cdr import canonical
        from vehicle_sim.recording.writer import BagWriteError
        self.write_error = BagWriteError
        self.canonicalize = canonical
        self.bag = bag
        self.canonical = {}
        self.received = 0           # messages that came through the pipe
        self.error = None
        self.wall_period = 2.0 * flush_period
        self.last_flush_wall = time.monotonic()
        self.flushes_seen = 0

    def handle(self, kind, handle, t, payload):
        bag = self.bag
        if kind == _MESSAGE:
            self.received += 1
        if self.error is not None:      # the bag stopped: drain the pipe, count, write nothing
            return
        if kind == _MESSAGE:
            try:
                type_name = self.canonical.get(handle)
                if type_name is not None:
                    payload = self.canonicalize(payload, type_name)
                bag.write(handle, t, payload)      # may flush on message time
            except self.write_error as exc:  # disk full: the bag says so, and how to repair it
                self.error = str(exc)
            except Exception as exc:  # noqa: BLE001 -- bad payload: report, keep draining
                self.error = f'write: {exc}'
        elif kind == _TOPIC:
            spec = json.loads(payload)
            h = bag.add_topic(spec['name'], spec['type'], spec['qos'])
            if spec['canonicalize']:
                self.canonical[h] = spec['type']
        elif kind == _CUSTOM:
            spec = json.loads(payload)
            bag.set_custom_data(spec['key'], spec['value'])

    @property
    def written(self):
        """Messages in the file (a failed bag counts what is on disk, see BagWriter)."""
        return self.bag.message_count

    @property
    def dropped(self):
        return self.received - self.written

    def progress(self):
        now = time.monotonic()
        if self.error is None:
            try:
                self.bag.sync_metadata()       # topics / run setup on disk before any flush
            except Exception as exc:  # noqa: BLE001
                self.error = str(exc)
        if self.bag.flush_count != self.flushes_seen:
            self.last_flush_wall = now
        elif now - self.last_flush_wall >= self.wall_period and self.error is None:
            self.last_flush_wall = now
            try:
                self.bag.flush()
            except Exception as exc:  # noqa: BLE001
                self.error = str(exc)
        if self.bag.flush_count != self.flushes_seen or self.error:
            self.flushes_seen = self.bag.flush_count
            _reply({'written': self.written, 'flushes': self.flushes_seen, 'dropped': self.dropped,
                    'error': self.error or ''})


def _child_main(argv):
    import argparse
    parser = argparse.ArgumentParser(prog='vehicle_sim.recording.process_writer')
    parser.add_argument('path')
    parser.add_argument('--flush-period', type=float, default=0.5)
    parser.add_argument('--storage-preset-profile', default=DEFAULT_STORAGE_PRESET)
    parser.add_argument('--nice', type=int, default=19)
    args = parser.parse_args(argv)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)     # the bag ends when the pipe does
    try:
        from vehicle_sim.recording.writer import BagWriter
        bag = BagWriter(args.path, storage_preset=args.storage_preset_profile,
                        flush_every_ns=int(args.flush_period * 1e9))
    except Exception as exc:  # noqa: BLE001 -- reported to the parent, which raises it
        _reply({'error': str(exc), 'type': type(exc).__name__})
        return 1
    _reply({'ready': True, 'mcap': bag.mcap_name})
    # The bag is best effort next to the plant: SCHED_IDLE runs it only on a CPU nothing else
    # wants (2 cores, the plant uses ~1/3 of one), the buffer and the pipe absorb the waits;
    # the parent lifts it while it falls behind and at close (ProcessBagWriter.keep_up/close).
    # Set after the start-up (imports, file creation) so a busy machine does not delay it.
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (OSError, AttributeError):
        try:
            os.nice(args.nice)
        except OSError:
            pass
    child = _Child(bag, args.flush_period)
    fd = sys.stdin.fileno()
    buf = bytearray()
    head = _FRAME.size
    unpack = _FRAME.unpack_from
    while True:
        ready = select.select([fd], [], [], child.wall_period / 2)[0]
        if ready:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            buf += chunk
            off, end = 0, len(buf)
            while end - off >= head:
                kind, handle, t, n = unpack(buf, off)
                if end - off - head < n:
                    break
                child.handle(kind, handle, t, bytes(buf[off + head:off + head + n]))
                off += head + n
            del buf[:off]
        child.progress()
    # End of input (the parent closed, or died): finish at normal priority where allowed --
    # a killed parent can no longer lift our SCHED_IDLE, and a busy machine would starve us.
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass
    if buf:
        child.error = child.error or f'{len(buf)} bytes of a truncated frame at the end'
    try:
        bag.close()
    except Exception as exc:  # noqa: BLE001
        child.error = child.error or str(exc)
    _reply({'closed': True, 'written': child.written, 'dropped': child.dropped,
            'flushes': bag.flush_count, 'topics': bag.topic_counts(), 'error': child.error or ''})
    return 0


if __name__ == '__main__':
    sys.exit(_child_main(sys.argv[1:]))
