"""A node's PID gains as ROS parameters (the names of ``tentacle_control.pid.Pid``'s arguments,
as control_toolbox's PidROS declares them, under an optional prefix): declared with
descriptors and ranges, validated as a whole set before a change is swapped in.
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from tentacle_ros import node_support as ns

from .pid import ANTIWINDUP_STRATEGIES, Pid, PidGains

GAIN_NAMES = ("p", "i", "d", "u_clamp_max", "u_clamp_min", "i_clamp_max", "i_clamp_min",
              "antiwindup_strategy", "tracking_time_constant", "error_deadband")


def gains_from(values: dict) -> PidGains:
    """A validated PidGains from parameter values (numbers as float); raises ValueError."""
    gains = PidGains(**{k: (v if k == "antiwindup_strategy" else float(v)) for k, v in values.items()})
    gains.validate()
    return gains


# name -> (description, range): None, or (low, high) with "out" for the output's own low end.
_DESCRIPTIONS = {
    "p": ("proportional gain (duty per unit strain)", None),
    "i": ("integral gain (duty per strain second)", None),
    "d": ("derivative gain (duty per strain/s)", None),
    "u_clamp_max": ("output maximum", ("out", 1.0)),
    "u_clamp_min": ("output minimum", ("out", 1.0)),
    "i_clamp_max": ("integral term maximum", None),
    "i_clamp_min": ("integral term minimum", None),
    "antiwindup_strategy": (f"one of {', '.join(ANTIWINDUP_STRATEGIES)}", None),
    "tracking_time_constant": ("back-calculation Tt, s (0 = automatic)", (0.0, None)),
    "error_deadband": ("no integration while |error| <= this", (0.0, None)),
}


def declare_pid_parameters(node: Node, defaults: PidGains, output_low: float = 0.0, prefix: str = "") -> PidGains:
    """Declare the PID parameters ``prefix`` + the names of Pid's arguments and return the set;
    the output clamps range over ``output_low`` .. 1 (a heater: 0; an antagonistic pair: -1)."""
    values = {}
    for name in GAIN_NAMES:
        description, bounds = _DESCRIPTIONS[name]
        low, high = (None, None) if bounds is None else bounds
        values[name] = ns.declare(node, prefix + name, getattr(defaults, name), description,
                                  low=output_low if low == "out" else low, high=high)
    return gains_from(values)


def update_gains(pid: Pid, params, prefix: str = "") -> SetParametersResult:
    """A set-parameters callback's body for a node's Pid: validate the whole new gain set
    (changed names merged over the current ones) before swapping it in; keep the old on error."""
    changes = {p.name[len(prefix):]: p.value for p in params
               if p.name.startswith(prefix) and p.name[len(prefix):] in GAIN_NAMES}
    if not changes:
        return SetParametersResult(successful=True)
    merged = {name: changes.get(name, getattr(pid.gains, name)) for name in GAIN_NAMES}
    try:
        candidate = gains_from(merged)
    except (TypeError, ValueError) as error:
        return SetParametersResult(successful=False, reason=str(error))
    pid.set_gains(candidate)
    return SetParametersResult(successful=True)
