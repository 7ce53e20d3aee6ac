"""
import-table: a measured table (text or MATLAB .mat) -> a bag the identification reads.

Real SMA data comes as tables: a temperature and a strain column, sometimes a time and a
stress or load column. This writes them as the driver would have published them, a rosbag2
bag (MCAP) with /bench/temperature, /bench/strain and /experiment/info, so that ``identify`` and
``evaluate-model --bag`` take them like a recording of the bench.

Layouts read:
- text: one row per sample, separated by whitespace or commas; blank lines and lines starting
  with ``#`` are skipped; a first row that is not all numbers is the header (column names).
- .mat (scipy.io.loadmat, MATLAB 5 to 7.2 files; 7.3 is HDF5 and is refused with that said):
  either one 2-D numeric matrix, whose columns are 0, 1, ..., or numeric vectors of one length,
  whose names are the variables'.

A column is named by its header name (case-insensitive) or its 0-based index. Every assumption
the import makes is written into /experiment/info ("assumptions"), where ``identify`` and a
reader of the bag find it.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_model.documents import read_text
from tentacle_model.topics import BENCH_TOPICS, EXPERIMENT_INFO
from tentacle_ros import messages

from .store import rosbags_qos, typestore
from .writer import BagWriter, finish_bag

LOAD_UNITS = ("N", "MPa")


class TableError(ValueError):
    """A table that cannot be imported as asked; the message names the file and what to change."""


@dataclass
class Table:
    path: Path
    names: list[str]  # one per column
    values: np.ndarray  # samples x columns

    def column(self, spec: str, role: str) -> tuple[str, np.ndarray]:
        """Return the column ``spec``: a header name (any case) or a 0-based index."""
        lowered = [n.lower() for n in self.names]
        if spec.lower() in lowered:
            k = lowered.index(spec.lower())
        elif spec.isdigit() and int(spec) < len(self.names):
            k = int(spec)
        else:
            raise TableError(f"{self.path}: no column '{spec}' for the {role} (columns: "
                             f"{', '.join(f'{i}={n}' for i, n in enumerate(self.names))})")
        column = self.values[:, k]
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            raise TableError(f"{self.path}: the {role} column '{self.names[k]}' is not finite in "
                             "sample "
                             f"{bad[0]} ({bad.size} sample(s) in all)")
        return self.names[k], column


def read_table(path: str | Path) -> Table:
    """Read ``path`` as one of the layouts of the module's docstring."""
    path = Path(path)
    if not path.is_file():
        raise TableError(f"{path}: no such file")
    return _read_mat(path) if path.suffix.lower() == ".mat" else _read_text(path)


def _read_text(path: Path) -> Table:
    rows: list[list[float]] = []
    names: list[str] | None = None
    for lineno, line in enumerate(read_text(path, TableError)[0].splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [c for c in stripped.replace(",", " ").split()]
        try:
            row = [float(c) for c in cells]
        except ValueError:
            if names is None and not rows:
                names = cells
                continue
            bad = next(c for c in cells if not _is_number(c))
            raise TableError(f"{path}:{lineno}: '{bad}' is not a number") from None
        width = len(names) if names is not None else (len(rows[0]) if rows else len(row))
        if len(row) != width:
            raise TableError(f"{path}:{lineno}: {len(row)} values where the table has {width} "
                             "columns")
        rows.append(row)
    if len(rows) < 2:
        raise TableError(f"{path}: fewer than two rows of numbers")
    values = np.array(rows, dtype=float)
    return Table(path, names or [str(k) for k in range(values.shape[1])], values)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_mat(path: Path) -> Table:
    from scipy.io import loadmat

    try:
        content = loadmat(path)
    except NotImplementedError:
        raise TableError(f"{path}: a MATLAB 7.3 (HDF5) file; save it with -v7 or as "
                         "text") from None
    except Exception as error:
        raise TableError(f"{path}: not a readable .mat file ({error})") from None
    arrays = {k: np.asarray(v) for k, v in content.items()
              if not k.startswith("__") and isinstance(v,
                                                       np.ndarray)
              and np.issubdtype(v.dtype, np.number)}
    matrices = {k: v for k, v in arrays.items() if v.ndim == 2 and min(v.shape) > 1}
    vectors = {k: v.ravel() for k,
               v in arrays.items() if v.ndim <= 2 and min(v.shape, default=0) == 1}
    if len(matrices) == 1 and not vectors:
        values = next(iter(matrices.values())).astype(float)
        # samples down the rows
        values = values if values.shape[0] >= values.shape[1] else values.T
        return Table(path, [str(k) for k in range(values.shape[1])], values)
    lengths = {v.size for v in vectors.values()}
    if vectors and len(lengths) == 1 and lengths.pop() >= 2:
        return Table(path, list(vectors),
                     np.column_stack([v.astype(float) for v in vectors.values()]))
    found = ", ".join(f"{k} {v.shape}" for k, v in arrays.items()) or "no numeric variable"
    raise TableError(f"{path}: expected one numeric matrix or numeric vectors of one length; "
                     f"found {found}")


def import_table(path: str | Path, out: str | Path, *, temperature: str, strain: str,
                 time_column: str | None = None,
                 period_s: float | None = None, load: float | None = None,
                 load_column: str | None = None,
                 load_unit: str = "N", invert_strain: bool = False) -> dict:
    """Write the table at ``path`` as the bag ``out``; returns /experiment/info's content."""
    if (load is None) == (load_column is None):
        raise TableError("give the load either as --load VALUE or as --load-column COL")
    if load_unit not in LOAD_UNITS:
        raise TableError(f"load unit '{load_unit}': {' or '.join(LOAD_UNITS)}")
    if time_column is not None and period_s is not None:
        raise TableError("give the time either as --time COL or as --period S, not both")
    out = Path(out)
    if out.exists():
        raise TableError(f"{out} already exists; a bag is never overwritten")
    table = read_table(path)
    assumptions: list[str] = []
    temperature_name, temperature_c = table.column(temperature, "temperature")
    strain_name, strain_values = table.column(strain, "strain")
    if time_column is not None:
        time_name, t = table.column(time_column, "time")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise TableError(f"{table.path}: the time column '{time_name}' does not rise at "
                             f"sample {k + 1} "
                             f"({t[k]:g} then {t[k + 1]:g})")
        t = t - t[0]
    else:
        period = 1.0 if period_s is None else period_s
        if not (np.isfinite(period) and period > 0):
            raise TableError(f"--period {period_s}: a positive number of seconds")
        t = period * np.arange(len(temperature_c))
        assumptions.append(f"no time column: one sample every {period:g} s"
                           + (" (the default)" if period_s is None else ""))
    if invert_strain:
        top = float(np.max(strain_values))
        strain_values = top - strain_values
        assumptions.append(f"strain stored as (column maximum {top:.6g} - value): rising with "
                           "temperature, "
                           "the model's convention")
    if float(np.ptp(strain_values)) == 0.0:
        raise TableError(f"{table.path}: the strain column '{strain_name}' is constant")
    if load_column is not None:
        load_name, loads = table.column(load_column, "load")
        load = float(np.median(loads))
        assumptions.append(f"load: the median of column '{load_name}', {load:.6g} {load_unit} "
                           f"(the column spans {np.min(loads):.6g}..{np.max(loads):.6g})")
    assumptions.append("the recording's own start time is unknown: the bag's timeline starts at "
                       "the import")
    info = {"experiment": "import-table", "source": str(table.path), "load": load,
            "load_unit": load_unit,
            "columns": {"temperature": temperature_name, "strain": strain_name,
                        **({"time": time_column} if time_column is not None else {}),
                        **({"load": load_column} if load_column is not None else {})},
            "samples": int(len(t)), "assumptions": assumptions}
    if load_unit == "N":
        info["load_n"] = load
    _write_bag(out, t, temperature_c, strain_values, info)
    return info


def _write_bag(out: Path, t: np.ndarray, temperature_c: np.ndarray, strain: np.ndarray,
               info: dict) -> None:
    store = typestore()
    types = store.types
    sensor = rosbags_qos(reliable=False, depth=5)
    topics = {"/bench/temperature": (BENCH_TOPICS["/bench/temperature"], sensor),
              "/bench/strain": (BENCH_TOPICS["/bench/strain"], sensor),
              EXPERIMENT_INFO: ("std_msgs/msg/String",
                                rosbags_qos(reliable=True, depth=1, transient_local=True))}
    partial = out.with_name(out.name + ".partial")
    writer = BagWriter(partial, topics)
    start_ns = time.time_ns()
    writer.write(EXPERIMENT_INFO, start_ns,
                 bytes(store.serialize_cdr(types["std_msgs/msg/String"](data=json.dumps(info)),
                                           "std_msgs/msg/String")))
    for seconds, celsius, value in zip(t, temperature_c, strain):
        ns = start_ns + int(round(float(seconds) * 1e9))
        h = messages.header(ns // 1_000_000_000, ns % 1_000_000_000)
        # The table's thermocouple noise is unknown (variance 0, the message's rule); no
        # displacement.
        for topic, tree in (("/bench/temperature",
                             messages.temperature_message(h, float(celsius), 0.0)),
                            ("/bench/strain", messages.strain_message(h, float(value), math.nan))):
            writer.write(topic, ns, bytes(store.serialize_cdr(
                messages.to_rosbags(store, BENCH_TOPICS[topic], tree), BENCH_TOPICS[topic])))
    writer.close()
    finish_bag(partial, out)
