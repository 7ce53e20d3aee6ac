"""
Rewrite the interpreter prefix that the ROS 2 PyPI wheels hard-code in their CMake exports.

The message wheels are built under /opt/python/cp311-cp311 and their exported CMake
targets name that prefix's Python and NumPy include directories; CMake then refuses to
generate a rosidl package that depends on them. This points them at this interpreter.
Idempotent: a second run finds nothing to rewrite.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PREFIX = "/opt/python/cp311-cp311"


def replacements() -> list[tuple[str, str]]:
    """Longest first, so the NumPy path is not cut by the bare-prefix rule."""
    return [
        (f"{BUILD_PREFIX}/lib/python3.11/site-packages/numpy/_core/include", numpy.get_include()),
        (f"{BUILD_PREFIX}/include/python3.11", sysconfig.get_paths()["include"]),
    ]


def main(prefix: str) -> int:
    share = Path(prefix) / "share"
    if not share.is_dir():
        print(f"fix_cmake_prefix: {share} does not exist", file=sys.stderr)
        return 1
    rewritten = 0
    for path in share.rglob("*.cmake"):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        if BUILD_PREFIX not in text:
            continue
        for old, new in replacements():
            text = text.replace(old, new)
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        rewritten += 1
    print(f"[tentacle] rewrote the interpreter prefix in {rewritten} CMake export file(s)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
