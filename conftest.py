"""Test-session isolation: DDS participants of this run stay on a domain of their own."""

import os

from tentacle_bringup.graph import free_domain_id

# One domain per pytest process (a locked id of 1..101), localhost discovery only: parallel runs
# never hear each other.
os.environ["ROS_DOMAIN_ID"] = str(free_domain_id())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
