"""
Output files that are never lost: written whole or not at all, never over one by accident.

Every file the stack writes for a user (models, calibrations, reports, summaries, metrics) goes
through ``write_text``: the text goes to a temporary file in the same folder, is flushed to the
disk, and only then renamed over the target, so a full disk, a kill or a crash mid-write leaves
the old file as it was. ``check_output`` is the commands' rule before any work starts: a folder
where a file is expected, a missing folder, or an existing file without ``force`` is refused with
one line that says what to change.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class OutputError(ValueError):
    """An output that cannot be written as asked; the message names the path and what to change."""


def check_output(path: str | Path, *, force: bool, option: str = "--out") -> Path:
    """
    Return ``path`` if a file may be written there.

    ``path`` if a file may be written there: not a folder, its folder existing, and not an
    existing file unless ``force``. ``option`` names the command-line option in the message.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; {option} names the file to write (e.g. "
                          f"{path / 'model.json'})")
    if not path.parent.is_dir():
        raise OutputError(f"{path.parent}: no such folder for {option} {path}")
    if path.exists() and not force:
        raise OutputError(f"{path}: already exists; pass --force to replace it (the old file "
                          "stays until "
                          "the new one is complete)")
    return path


def write_text(path: str | Path, text: str) -> Path:
    """
    Write ``text`` into ``path`` atomically.

    ``text`` into ``path`` atomically: a temporary file beside it, flushed and synced, then
    renamed over it. On any failure (ENOSPC, EFBIG, a kill) the old file is untouched and the
    temporary one removed; the error is an OutputError that names ``path``.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, not a file to write")
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(handle, _mode_for(path))
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as error:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        if isinstance(error, OSError):
            raise OutputError(f"{path}: not written ({error.strerror or error}); the old file, if "
                              "any, "
                              "is unchanged") from None
        raise
    return path


def _mode_for(path: Path) -> int:
    """
    Return the replaced file's permissions, or a new file's.

    The replaced file's permissions, or a new file's (0666 less the umask): mkstemp's 0600 would
    make a model unreadable to the lab's other accounts.
    """
    try:
        return path.stat().st_mode & 0o777
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask
