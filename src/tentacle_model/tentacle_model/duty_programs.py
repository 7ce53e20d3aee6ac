"""
What a duty program is, and the duty that saturates the thesis's spring.

Plain facts shared by the plant (``bench``, which plays programs), the firmware's stand-in and the
identification programs (``tentacle_control.identification_schedules``), without the plant.
"""

from __future__ import annotations

# Duty that takes the wire to austenite saturation at the thesis's loads (Appendix E.2: the
# strain stops rising at 15 % duty): the top of every designed duty program.
SATURATION_DUTY = 0.15
DutyProgram = list[tuple[float, float]]  # (duty, seconds) holds
