"""
A node's PID gains as ROS parameters.

A node's PID gains as ROS parameters (the names of ``tentacle_control.pid.Pid``'s arguments,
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


# A gain above this saturates the duty on an error of 1e-3 (0.1 % strain, 0.06 degrees): no loop of
# the stack's is tuned within two decades of it, so a larger one is a typo (1e308, an extra digit).
GAIN_MAX = 1000.0

# name -> (description, range): None, or (low, high) with "out" for the output's own low end. Every
# number is bounded, so a change through SetParameters meets the same ranges as the start-up file:
# a negative gain heats on the wrong side of the error, and the integral term of a duty beyond
# +/-1 clamps nothing.
_DESCRIPTIONS = {
    "p": ("proportional gain (duty per unit error)", (0.0, GAIN_MAX)),
    "i": ("integral gain (duty per unit error and second)", (0.0, GAIN_MAX)),
    "d": ("derivative gain (duty per unit error per second)", (0.0, GAIN_MAX)),
    "u_clamp_max": ("output maximum", ("out", 1.0)),
    "u_clamp_min": ("output minimum", ("out", 1.0)),
    "i_clamp_max": ("integral term maximum", (-1.0, 1.0)),
    "i_clamp_min": ("integral term minimum", (-1.0, 1.0)),
    "antiwindup_strategy": (f"one of {', '.join(ANTIWINDUP_STRATEGIES)}", None),
    "tracking_time_constant": ("back-calculation Tt, s (0 = automatic)", (0.0, 3600.0)),
    "error_deadband": ("no integration while |error| <= this", (0.0, 1.0)),
}


def bounds(name: str, output_low: float) -> tuple[float | None, float | None]:
    """Return the range of gain parameter ``name`` for an output spanning ``output_low`` .. 1."""
    _, limits = _DESCRIPTIONS[name]
    if limits is None:
        return None, None
    low, high = limits
    return (output_low if low == "out" else low), high


def gains_from(values: dict, output_low: float = 0.0) -> PidGains:
    """
    Return a validated PidGains from parameter values; raise ValueError.

    A validated PidGains from parameter values (numbers as float) for a duty output spanning
    ``output_low`` .. 1: every number in its declared range (the same ranges the node's
    descriptors give, so a file, a SetParameters call and an in-process run meet one rule), Pid's
    own rules, and an output range that is a range (u_clamp_min < u_clamp_max: equal ones hold the
    heater at one duty whatever the error). Raises ValueError.
    """
    gains = PidGains(**{k: (v if k == "antiwindup_strategy" else float(v)) for k,
                        v in values.items()})
    gains.validate()
    for name in GAIN_NAMES:
        low, high = bounds(name, output_low)
        value = getattr(gains, name)
        if (low is not None and not value >= low) or (high is not None and not value <= high):
            raise ValueError(f"PID parameter '{name}' = {value:g} is outside {low:g} .. {high:g}")
    if not gains.u_clamp_min < gains.u_clamp_max:
        raise ValueError(f"u_clamp_min ({gains.u_clamp_min:g}) must be below u_clamp_max "
                         f"({gains.u_clamp_max:g})")
    return gains


def declare_pid_parameters(node: Node, defaults: PidGains, output_low: float = 0.0,
                           prefix: str = "") -> PidGains:
    """
    Declare the PID parameters ``prefix`` + the names of Pid's arguments; return the set.

    Declare the PID parameters ``prefix`` + the names of Pid's arguments and return the set;
    the output clamps range over ``output_low`` .. 1 (a heater: 0; an antagonistic pair: -1).
    """
    values = {}
    for name in GAIN_NAMES:
        low, high = bounds(name, output_low)
        values[name] = ns.declare(node, prefix + name, getattr(defaults, name),
                                  _DESCRIPTIONS[name][0],
                                  low=low, high=high)
    return gains_from(values, output_low)


def update_gains(pid: Pid, params, prefix: str = "",
                 output_low: float = 0.0) -> SetParametersResult:
    """
    Validate and swap in a node's new PID gains (a set-parameters callback's body).

    A set-parameters callback's body for a node's Pid: validate the whole new gain set
    (changed names merged over the current ones) before swapping it in; keep the old on error.
    """
    changes = {p.name[len(prefix):]: p.value for p in params
               if p.name.startswith(prefix) and p.name[len(prefix):] in GAIN_NAMES}
    if not changes:
        return SetParametersResult(successful=True)
    merged = {name: changes.get(name, getattr(pid.gains, name)) for name in GAIN_NAMES}
    try:
        candidate = gains_from(merged, output_low)
    except (TypeError, ValueError) as error:
        return SetParametersResult(successful=False, reason=str(error))
    pid.set_gains(candidate)
    return SetParametersResult(successful=True)
