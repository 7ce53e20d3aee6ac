"""Test-session isolation: DDS participants of this run stay on a domain of their own."""

import os

# One domain per pytest process, localhost discovery only: parallel runs never hear each other.
os.environ["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
