"""Recording: rosbag2 MCAP writer (writer.py) and the node's topic table (topics.py)."""
from .topics import OUTPUT_TOPICS, TopicSpec, command_topics, output_topic, qos_dict, resolve  # noqa: F401
from .writer import AsyncBagWriter, BagWriter, is_complete, message_definition, repair  # noqa: F401
