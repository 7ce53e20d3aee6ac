"""
Progress of long runs on stderr, with the elapsed time and an ETA.

On a terminal each label is a tqdm bar redrawn in place; in a log (CI, ``> file``) it is one
line per 25 %, with the same elapsed time and ETA, so that a log stays short. ``run_of(k, n)``
prefixes every label inside it with "run k of N", which is what a user waiting on a demo wants
to know first.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import time
from collections.abc import Iterator

from tqdm import tqdm

LABEL_WIDTH = 34
BAR_FORMAT = "  {desc} {bar:30} {percentage:3.0f} % [{elapsed} elapsed, ETA {remaining}]"

_bars: dict[str, tqdm] = {}
_logged: dict[str, tuple[float, int]] = {}  # label -> (start, last quarter written; 4 = ended)
_prefix: list[str] = []


@contextlib.contextmanager
def run_of(index: int, count: int, kind: str = "run") -> Iterator[None]:
    """Label every progress line inside with "<kind> index of count" (1-based)."""
    _prefix.append(f"{kind} {index} of {count}: ")
    try:
        yield
    finally:
        _prefix.pop()


def progress(label: str, fraction: float) -> None:
    """
    Report ``fraction`` (0..1) of ``label`` done.

    1.0 ends that label's bar (said once, however often it is reported); a smaller fraction after
    the end starts the label afresh.
    """
    fraction = min(max(fraction, 0.0), 1.0)
    title = f"{''.join(_prefix)}{label}"
    percent = int(100 * fraction)
    if sys.stderr.isatty():
        bar = _bars.get(title)
        ended = bar is not None and bar.n >= 100
        if ended and percent >= 100:
            return
        if bar is None or ended:
            # A pty that reports a 0 x 0 size would make tqdm draw nothing.
            columns, rows = shutil.get_terminal_size(fallback=(100, 24))
            bar = _bars[title] = tqdm(total=100, desc=f"{title:<{LABEL_WIDTH}}",
                                      bar_format=BAR_FORMAT,
                                      file=sys.stderr, leave=True, ncols=columns, nrows=rows)
        bar.update(percent - bar.n)
        if percent >= 100:
            bar.close()
        return
    now = time.monotonic()
    start, last = _logged.get(title, (now, -1))
    quarter = percent // 25
    if quarter == last:
        return
    if last == 4:  # the label ended before: a new round
        start = now
    _logged[title] = (start, quarter)
    elapsed = now - start
    eta = tqdm.format_interval(elapsed * (1.0 - fraction) / fraction) if fraction > 0 else "?"
    sys.stderr.write(f"  {title:<{LABEL_WIDTH}} {25 * quarter:3d} % "
                     f"[{tqdm.format_interval(elapsed)} elapsed, ETA {eta}]\n")
    sys.stderr.flush()
