"""
bench_ffb: the bench controller with ``law`` ffb by default.

bench_ffb: the bench controller (``bench_controller``) under this name with ``law`` ffb by
default: the feedforward-feedback cascade of thesis fig. 3.13 (§3.5), T_ff from preisach_server
(``model_service``).
"""

from __future__ import annotations

from .bench_controller import alias


def main(args: list[str] | None = None) -> int:
    return alias("bench_ffb", "ffb", args)


if __name__ == "__main__":
    raise SystemExit(main())
