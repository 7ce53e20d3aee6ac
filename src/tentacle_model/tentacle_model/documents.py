"""
Reading the files users hand the stack (models, calibrations, tables, points), refusing damage.

Every reader here fails with one line that names the file and what is wrong with it, never a
traceback and never a silent accept: text in UTF-8 (a byte-order mark is dropped; UTF-16 with its
mark, as spreadsheet exports write, is read too), JSON without NaN or Infinity, nested no deeper
than ``JSON_DEPTH_MAX``, and no number beyond ``NUMBER_MAX`` in magnitude.
"""

from __future__ import annotations

import codecs
import json
import math
from pathlib import Path
from typing import Any

# The deepest a stack's JSON document nests (a model's surfaces: object, list of loads, rows,
# values); a deeper one is not a file of ours, and Python's parser would exhaust its stack first.
JSON_DEPTH_MAX = 16
# No quantity of these files in SI (degC, N, J/K, W/K, s, V, a strain, a polynomial coefficient
# in rad per volt power) comes near this; a larger one overflows the arithmetic that uses it.
NUMBER_MAX = 1e9
# Names a shipped file made on the virtual plant (a calibration, a thermal model, a guard) where a
# node takes a user's file: on a real device the shipped one loads only by this name.
VIRTUAL_FILE = "virtual"


def virtual_or_named(value: str, shipped: Path, *, virtual_plant: bool, what: str,
                     make_yours: str, parameter: str, error: type[Exception]) -> Path:
    """
    Return the file a node loads for ``value``: the user's, or the shipped one made on the plant.

    ``VIRTUAL_FILE`` names the shipped one anywhere; '' takes it on the virtual plant only. On a
    real device '' is refused (``error``): the shipped file describes the virtual plant's springs
    or sensors, and would be used there without anyone having asked for it.
    """
    if value == VIRTUAL_FILE or (not value and virtual_plant):
        return shipped
    if not value:
        raise error(f"no {parameter} on a real device: the shipped {what} was made on the virtual "
                    f"plant, not on this one; {make_yours} and pass {parameter}:=FILE, or "
                    f"{parameter}:={VIRTUAL_FILE} to use the virtual one by name")
    return Path(value)


def read_text(path: str | Path, error: type[Exception]) -> tuple[str, str]:
    """
    Read the text of ``path``; return it and the encoding it was read in.

    The text of ``path`` and the encoding it was read in: UTF-8 (its BOM dropped), UTF-16 with
    a BOM, else ``error`` naming the file (a binary file is not text).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as problem:
        raise error(f"{path}: cannot be read ({problem.strerror or problem})") from None
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        encoding = "utf-16"
    else:
        encoding = "utf-8-sig"
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as problem:
        raise error(f"{path}: not UTF-8 text (byte {problem.start}: "
                    f"{raw[problem.start:problem.start + 1]!r}); "
                    "save it as UTF-8") from None
    if "\x00" in text:
        raise error(f"{path}: holds NUL characters: a binary file, not text")
    return text, encoding


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def read_json(path: str | Path, error: type[Exception], what: str) -> Any:
    """Read the JSON document of ``path`` (``what`` names it in messages), with ``check_json``."""
    path = Path(path)
    text, _ = read_text(path, error)
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise error(f"{path}: nested deeper than a {what} ever is") from None
    except ValueError as problem:  # JSONDecodeError, and NaN / Infinity
        raise error(f"{path}: not a {what} ({problem})") from None
    check_json(path, data, error)
    return data


def read_document(path: str | Path, error: type[Exception], what: str, file_format: str,
                  versions: tuple[int, ...], remedy: str) -> dict:
    """
    Read a JSON document of ``file_format`` in one of ``versions``; else ``error`` saying so.

    The one check of every file the stack writes (models, calibrations): that it is an object of
    its format, in a version this build reads; ``remedy`` says how to make a current one.
    """
    path = Path(path)
    data = read_json(path, error, what)
    if not isinstance(data, dict) or data.get("format") != file_format:
        raise error(f"{path}: not a {file_format} file")
    if data.get("version") not in versions:
        raise error(f"{path}: {what} version {data.get('version')} is not supported (this build "
                    f"reads {', '.join(map(str, versions))}; {remedy})")
    return data


def check_json(path: Path, data: Any, error: type[Exception]) -> None:
    """
    Refuse a document nested too deep or holding too large a number.

    Refuse a document nested deeper than JSON_DEPTH_MAX or holding a number beyond NUMBER_MAX,
    naming where (``$.surfaces[0][3]``).
    """
    stack: list[tuple[Any, str, int]] = [(data, "$", 1)]
    while stack:
        value, where, depth = stack.pop()
        if depth > JSON_DEPTH_MAX:
            raise error(f"{path}: {where} is nested deeper than {JSON_DEPTH_MAX} levels")
        if isinstance(value, dict):
            stack.extend((item, f"{where}.{key}", depth + 1) for key, item in value.items())
        elif isinstance(value, list):
            stack.extend((item, f"{where}[{index}]", depth + 1) for index,
                         item in enumerate(value))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value) or abs(value) > NUMBER_MAX:
                shown = repr(value) if len(repr(value)) <= 24 else repr(value)[:20] + "..."
                raise error(f"{path}: {where} = {shown} is beyond {NUMBER_MAX:g} in magnitude")
