"""
The bench's load commands, as both drivers take them: a torque for the ODrive, or a force.

/bench/load_torque is the ODrive's torque (N·m); /bench/load_force the load in newtons, turned
into that torque with the spool radius of the bench's own configuration (``load.
motor_spool_radius_m``), so a user never converts by hand. The spool only pulls: a negative
torque would unwind it against the spring and slacken the rope, and one above the limit (the
firmware's compiled 1 N·m, or less: the motor's) would be clamped somewhere the user does not
see; both are refused, said in the log and counted, and the torque in force stays.
"""

from __future__ import annotations

import math

FIRMWARE_TORQUE_LIMIT_NM = 1.0  # PROTOCOL.md TORQUE: the firmware clamps to +-1 N m


def plant_torque_limit_nm(motor_torque_limit_nm: float) -> float:
    """Return the virtual bench's limit: the firmware's, or its motor's if that is lower."""
    return min(FIRMWARE_TORQUE_LIMIT_NM, motor_torque_limit_nm)


class LoadCommands:
    """Check load commands against ``limit_nm``; ``spool_radius_m`` turns a force into torque."""

    def __init__(self, limit_nm: float, spool_radius_m: float):
        if not (0.0 < limit_nm <= FIRMWARE_TORQUE_LIMIT_NM):
            raise ValueError(f"load torque limit {limit_nm} N m: 0 < limit <= "
                             f"{FIRMWARE_TORQUE_LIMIT_NM:g} (the firmware's)")
        if not spool_radius_m > 0.0:
            raise ValueError(f"spool radius {spool_radius_m} m must be > 0")
        self.limit_nm = limit_nm
        self.spool_radius_m = spool_radius_m
        self.refused = 0

    def torque(self, torque_nm: float) -> tuple[float | None, str]:
        """Return the torque to send (None: refused) and, when refused, why."""
        if not math.isfinite(torque_nm):
            return self._refuse(f"load torque {torque_nm} refused (not finite)")
        if torque_nm < 0.0:
            return self._refuse(f"load torque {torque_nm:.3f} N m refused: the spool only pulls "
                                "(a negative torque unwinds it and slackens the rope)")
        if torque_nm > self.limit_nm:
            return self._refuse(f"load torque {torque_nm:.3f} N m refused: above the limit "
                                f"{self.limit_nm:g} N m "
                                f"({self.limit_nm / self.spool_radius_m:.2f} N on the spool)")
        return torque_nm, ""

    def force(self, force_n: float) -> tuple[float | None, str]:
        """Return the torque for a load of ``force_n`` newtons on the spool (None: refused)."""
        if not math.isfinite(force_n):
            return self._refuse(f"load force {force_n} refused (not finite)")
        torque, problem = self.torque(force_n * self.spool_radius_m)
        return torque, problem and f"load {force_n:.3f} N: {problem}"

    def _refuse(self, problem: str) -> tuple[None, str]:
        self.refused += 1
        return None, problem
