"""Recording: rosbag2 MCAP writer (writer.py), the node's recorder process (process_writer.py,
import it from there: it is also the child's `python -m` entry) and the node's topic table
(topics.py)."""
from .topics import OUTPUT_TOPICS, TopicSpec, command_topics, output_topic, qos_dict, resolve  # noqa: F401
from .writer import BagWriter, is_complete, message_definition, repair  # noqa: F401
