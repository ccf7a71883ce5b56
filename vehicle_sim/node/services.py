"""~/reset and ~/pause under a flood of requests (issue 17, defect 7; docs/NODE.md, Services).

Before: the executor's ~/reset callback waited (up to 2 s) for the stepping thread to do the
reset, so the single executor thread served one request at a time while the rest piled up
in a request queue of depth 10 (the rclpy default) and were dropped by the middleware: of
1000 requests sent at once, 30 were answered in 60 s.

Now:
- both services have a bounded request queue of SERVICE_QUEUE_DEPTH (reliable, volatile,
  keep last): up to that many requests may be outstanding at once; beyond it the
  middleware drops the oldest (their callers time out), nothing grows without bound;
- ~/reset is served by the stepping thread itself (CoalescedReset, in the node's polled
  callback group, like the command subscriptions): at each tick it takes the requests that
  are waiting (at most MAX_RESETS_PER_TICK, so a flood cannot stall the plant), runs ONE
  reset for all of them and answers every caller with the same result, after the reset
  took effect. No thread waits on another; the executor stays free for ~/pause and the
  parameter services, which answer at once.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

SERVICE_QUEUE_DEPTH = 1000       # requests that may be outstanding per service
MAX_RESETS_PER_TICK = 50         # requests taken (and answered) per stepping tick


def service_qos(depth=SERVICE_QUEUE_DEPTH):
    """QoS of the node's services: the rclpy default (reliable, volatile) with a deeper,
    bounded request queue."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _never_called(request, response):    # the executor never runs a polled service
    raise RuntimeError('~/reset is served by the stepping thread (CoalescedReset.serve)')


class CoalescedReset:
    """A std_srvs/Trigger service served by polling (`serve`, from the stepping thread).

    reset(): does the reset and returns the text of the answer; an exception is answered
    with success=False and its text (and the caller still gets an answer)."""

    def __init__(self, node, name, reset, callback_group, limit=MAX_RESETS_PER_TICK):
        self.service = node.create_service(Trigger, name, _never_called, qos_profile=service_qos(),
                                           callback_group=callback_group)
        self._reset = reset
        self.limit = limit
        self.requests = 0            # requests answered
        self.resets = 0              # resets run for them

    def _take(self):
        headers = []
        handle = self.service.handle
        with handle:
            for _ in range(self.limit):
                taken = handle.service_take_request(Trigger.Request)
                header = taken[1] if taken is not None else None
                if header is None:
                    break
                headers.append(header)
        return headers

    def serve(self):
        """Take the waiting requests, reset once, answer each. Returns how many."""
        headers = self._take()
        if not headers:
            return 0
        try:
            message = self._reset()
            success = True
        except Exception as exc:  # noqa: BLE001 -- answered, never left hanging
            success, message = False, f'reset failed: {type(exc).__name__}: {exc}'
        self.resets += 1
        self.requests += len(headers)
        if len(headers) > 1:
            message += f' (one reset for {len(headers)} requests waiting)'
        for header in headers:
            self.service.send_response(Trigger.Response(success=success, message=message), header)
        return len(headers)
