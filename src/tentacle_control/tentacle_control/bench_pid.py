"""
bench_pid: the bench controller with ``law`` pid by default.

bench_pid: the bench controller (``bench_controller``) under this name with ``law`` pid by
default: the thesis's PID on the measured strain (§3.4, eq. 3.6).
"""

from __future__ import annotations

from .bench_controller import alias


def main(args: list[str] | None = None) -> int:
    return alias("bench_pid", "pid", args)


if __name__ == "__main__":
    raise SystemExit(main())
