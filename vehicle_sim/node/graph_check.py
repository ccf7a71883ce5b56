"""Publishers of another message type on the command topics (issue 17, defect 6).

DDS matches a writer and a reader only when their types agree: a controller that publishes
std_msgs/String or Float32 on a Float64 command topic never reaches the plant, and nothing
says so (`ros2 topic info -v` shows both types, if one thinks of looking). The node asks the
ROS graph once a second (from the diagnostics job in the stepping thread's slack; a query
of the three command topics costs ~15 us) which publishers its command topics have, and
reports those of another type: in /diagnostics (status 'vehicle_sim: commands', WARN, with
one value per publisher) and in the log, one line per publisher when it first appears
(topic, type found, type expected, publisher node, and the input_convention that would
take that type, if any).
"""
from collections import namedtuple

from msg_adapters import outputs as mo
from vehicle_sim.recording import topics as tp

Mismatch = namedtuple('Mismatch', 'topic found expected publisher')
MAX_LOG_LINES = 5            # per poll; a crowd of new publishers gets one summary line more
MAX_DIAG_VALUES = 10


def _publisher_name(info):
    namespace = info.node_namespace.rstrip('/')
    return f'{namespace}/{info.node_name}' if info.node_name else '(no ROS node)'


class CommandTypeCheck:
    """node: the rclpy node subscribing to the command topics of `convention`."""

    def __init__(self, node, convention):
        self._node = node
        self._logger = node.get_logger()
        self._convention = convention
        self._expected = {node.resolve_topic_name(s.name): s.type_name
                          for s in tp.command_topics(convention)}
        self._takes = {}            # (resolved topic, type) -> conventions subscribing to it
        for other in tp.INPUT_CONVENTIONS:
            for spec in tp.command_topics(other):
                key = (node.resolve_topic_name(spec.name), spec.type_name)
                self._takes.setdefault(key, []).append(other)
        self.mismatches = ()
        self._reported = set()

    def poll(self):
        """Query the graph; log the publishers of another type not reported before. Returns
        the current mismatches (a publisher that goes away and comes back is logged again)."""
        found = []
        for topic, expected in self._expected.items():
            for info in self._node.get_publishers_info_by_topic(topic):
                if info.topic_type != expected:
                    found.append(Mismatch(topic, info.topic_type, expected, _publisher_name(info)))
        new = [m for m in found if m not in self._reported]
        for m in new[:MAX_LOG_LINES]:
            self._logger.warn(self.describe(m))
        if len(new) > MAX_LOG_LINES:
            self._logger.warn(f'... and {len(new) - MAX_LOG_LINES} more publishers of another type '
                              'on the command topics (see /diagnostics)')
        self._reported = set(found)
        self.mismatches = tuple(found)
        return self.mismatches

    def describe(self, m):
        """One line: topic, type found, type expected, publisher, the convention that fits."""
        fits = self._takes.get((m.topic, m.found))
        hint = (f'; input_convention {" or ".join(fits)} takes {m.found} there' if fits else '')
        return (f'{m.topic}: publisher {m.publisher} sends {m.found}, this node expects '
                f'{m.expected} (input_convention {self._convention}): it never matches, its '
                f'commands are not received{hint}')

    def report(self, values, level, text):
        """Poll, then add the mismatches to the 'vehicle_sim: commands' status: values (dict,
        updated), level and text -> (level, text)."""
        mismatches = self.poll()
        values['wrong_type_publishers'] = len(mismatches)
        if not mismatches:
            return level, text
        for i, m in enumerate(mismatches[:MAX_DIAG_VALUES]):
            values[f'wrong_type_{i}'] = f'{m.topic}: {m.found} from {m.publisher} (expects {m.expected})'
        summary = f'{len(mismatches)} publisher(s) of another type on the command topics'
        return max(level, mo.WARN), (summary if text == 'ok' else f'{text}; {summary}')
