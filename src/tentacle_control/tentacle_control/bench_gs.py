"""
bench_gs: the bench controller with ``law`` gs by default.

bench_gs: the bench controller (``bench_controller``) under this name with ``law`` gs by
default: the PID with its loop gain scheduled on the model's dε/dT (thesis §3.6). The law keeps its
own copy of the hysteresis state from the thermocouple, so a step needs no service round trip.
"""

from __future__ import annotations

from .bench_controller import alias


def main(args: list[str] | None = None) -> int:
    return alias("bench_gs", "gs", args)


if __name__ == "__main__":
    raise SystemExit(main())
