"""Recording: rosbag2 MCAP writer (writer.py), the node's recorder process (process_writer.py,
import it from there: it is also the child's `python -m` entry), the node's topic table
(topics.py) and the storage presets (presets.py). The writer (numpy, mcap, yaml: ~0.2 s) is
imported when one of its names is first asked for."""
from .topics import OUTPUT_TOPICS, TopicSpec, command_topics, output_topic, qos_dict, resolve  # noqa: F401

_WRITER_NAMES = ('BagWriter', 'is_complete', 'message_definition', 'repair')


def __getattr__(name):
    if name in _WRITER_NAMES:
        from . import writer
        return getattr(writer, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
