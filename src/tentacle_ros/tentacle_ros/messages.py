"""
The bench's sample messages, described once.

The bench's sample messages, described once: what a driver publishes live and what a bag
writer stores are built from the same trees, so a recorded experiment and an imported table
carry the frame ids, units and fixed fields of a live run.

A message is a plain tree (nested dicts, lists for sequences) keyed by field name. Two
adapters turn a tree into a message: ``fill`` for an rclpy message object (the drivers) and
``to_rosbags`` for a rosbags type store (bag writers, no rclpy needed). Unnamed fields keep
their defaults (zero, empty), as an rclpy message does.

Conventions (docs/architecture.md): strain on frame ``bench``, the thermocouple on frame
``thermocouple`` with its noise as variance (0: unknown, the message's own rule), the heater's
power as a discharging battery (current negative, sensor_msgs/BatteryState), the spool as the joint
``spool``, the applied duty with no sender (the driver's echo, not a command).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tentacle_model import topics

STRAIN_FRAME = "bench"
THERMOCOUPLE_FRAME = "thermocouple"
SPOOL_JOINT = "spool"
TENTACLE_FRAME = "tentacle_base"  # the joint states' frame


def header(sec: int, nanosec: int, frame_id: str = "") -> dict:
    return {"stamp": {"sec": int(sec), "nanosec": int(nanosec)}, "frame_id": frame_id}


def strain_message(h: dict, strain: float, displacement_m: float) -> dict:
    return {"header": {**h, "frame_id": STRAIN_FRAME}, "strain": float(strain),
            "displacement_m": float(displacement_m)}


def temperature_message(h: dict, celsius: float, variance: float) -> dict:
    return {"header": {**h, "frame_id": THERMOCOUPLE_FRAME}, "temperature": float(celsius),
            "variance": float(variance)}


def power_message(h: dict, battery_v: float, heater_a: float) -> dict:
    """
    Build the heater's supply as sensor_msgs/BatteryState.

    The heater's supply as sensor_msgs/BatteryState: discharging, so the current is negative;
    what it cannot know is NaN (the message's convention for unmeasured).
    """
    nan = math.nan
    return {"header": h, "voltage": float(battery_v), "current": -float(heater_a), "present": True,
            "power_supply_technology": 2,  # POWER_SUPPLY_TECHNOLOGY_LION
            "temperature": nan, "charge": nan, "capacity": nan, "design_capacity": nan,
            "percentage": nan}


def encoder_message(h: dict, spool_rad: float) -> dict:
    return {"header": h, "name": [SPOOL_JOINT], "position": [float(spool_rad)]}


def joints_message(h: dict, names, positions_rad) -> dict:
    """Build the tentacle's joint states (rad) on ``TENTACLE_FRAME``."""
    return {"header": {**h, "frame_id": TENTACLE_FRAME}, "name": list(names),
            "position": [float(p) for p in positions_rad]}


def duty_message(h: dict, channels: list[int], duties: list[float], sender: str = "") -> dict:
    return {"header": h, "channels": [int(c) for c in channels],
            "duty": [float(d) for d in duties],
            "sender": sender}


def bench_sample(h: dict, *, strain: float, displacement_m: float, temperature_c: float | None,
                 temperature_variance: float, battery_v: float, heater_a: float, spool_rad: float,
                 duty: float, channel: int = 0) -> dict[str, dict]:
    """
    Build one firmware sample as its topics' trees (topic -> tree).

    One firmware sample as its topics' trees (topic -> tree), in the drivers' publish order;
    ``temperature_c`` None: no valid reading, no temperature message.
    """
    out = {topics.BENCH_STRAIN: strain_message(h, strain, displacement_m)}
    if temperature_c is not None:
        out[topics.BENCH_TEMPERATURE] = temperature_message(h, temperature_c, temperature_variance)
    out[topics.BENCH_POWER] = power_message(h, battery_v, heater_a)
    out[topics.BENCH_ENCODER] = encoder_message(h, spool_rad)
    out[topics.DUTY_CYCLE_APPLIED] = duty_message(h, [channel], [duty])
    return out


# --- adapters ---------------------------------------------------------------------------------
def fill(message: Any, tree: dict) -> Any:
    """``tree``'s values set on an rclpy message object (nested messages in place); returns it."""
    for name, value in tree.items():
        if isinstance(value, dict):
            fill(getattr(message, name), value)
        else:
            setattr(message, name, value)
    return message


_NUMPY = {"float32": np.float32, "float64": np.float64, "uint8": np.uint8, "int8": np.int8,
          "uint16": np.uint16,
          "int16": np.int16, "uint32": np.uint32, "int32": np.int32, "uint64": np.uint64,
          "int64": np.int64}
_DEFAULTS = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}


def to_rosbags(store: Any, msgtype: str, tree: dict) -> Any:
    """
    Build ``tree`` as an instance of ``msgtype`` from a rosbags type store.

    ``tree`` as an instance of ``msgtype`` from a rosbags type store; fields it does not name
    get their defaults (0, '', empty sequences).
    """
    values = {}
    for name, (kind, detail) in store.fielddefs[msgtype][1]:
        given = tree.get(name)
        if kind.name == "NAME":  # a nested message
            values[name] = to_rosbags(store, detail, given or {})
        elif kind.name == "BASE":
            base = detail[0]
            values[name] = given if given is not None else _DEFAULTS.get(base, 0)
        elif kind.name == "SEQUENCE" and detail[0][0].name == "BASE":
            base = detail[0][1][0]
            items = [] if given is None else given
            values[name] = list(items) if base == "string" else np.array(items, dtype=_NUMPY[base])
        else:
            raise ValueError(f"{msgtype}.{name}: this builder handles flat messages only")
    return store.types[msgtype](**values)
