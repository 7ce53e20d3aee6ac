"""
tentacle_bag: the stack's rosbag2/MCAP bags, as rosbag2 keeps bag I/O in packages of its own.

What other packages, the benchmarks and the tests may import is named here; the modules behind
it are this package's own business. No module here imports another tentacle package's internals
but ``tentacle_model`` (topic names, the plant's sample) and ``tentacle_ros.messages`` (the
message trees the drivers publish), so every reader and writer stores what a live run sends.
"""

from .cdr import CdrTemplate, FixedLayout, field_value
from .gaps import GAP_STATUS_NAME, Gap, GapDetector, header_stamp_ns
from .reader import (Series, bag_namespace, bag_timeline, bag_topics, experiment_info, first_duty,
                     read_bag, run_finished, timeline_check)
from .recovery import Recovered, recover_bag
from .sample_writer import SAMPLE_TOPICS, SampleWriter
from .store import BagError, rosbags_qos, typestore
from .table_import import LOAD_UNITS, Table, TableError, import_table, read_table
from .writer import FLUSH_PERIOD_S, BagWriter, finish_bag, set_aside

__all__ = [
    "BagError", "BagWriter", "CdrTemplate", "FLUSH_PERIOD_S", "FixedLayout", "GAP_STATUS_NAME",
    "Gap", "GapDetector", "LOAD_UNITS", "Recovered", "SAMPLE_TOPICS", "SampleWriter", "Series",
    "Table", "TableError", "bag_namespace", "bag_timeline", "bag_topics", "experiment_info",
    "field_value", "finish_bag", "first_duty", "header_stamp_ns", "import_table", "read_bag",
    "read_table", "recover_bag", "rosbags_qos", "run_finished", "set_aside", "timeline_check",
    "typestore",
]
