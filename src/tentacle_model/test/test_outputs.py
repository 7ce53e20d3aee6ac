"""
Output files: written whole or not at all.

Output files: written whole or not at all, an existing one refused unless forced, a folder named
as a file refused in one line; a full disk (a real file-size limit, in a child process) loses
nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from tentacle_model.outputs import OutputError, check_output, write_text


def test_an_existing_file_is_refused_unless_forced_and_a_folder_is_named(tmp_path):
    target = tmp_path / "model.json"
    assert check_output(target, force=False) == target
    target.write_text("{}")
    with pytest.raises(OutputError, match="already exists; pass --force"):
        check_output(target, force=False)
    assert check_output(target, force=True) == target
    with pytest.raises(OutputError, match="is a folder; --out names the file"):
        check_output(tmp_path, force=True)
    with pytest.raises(OutputError, match="no such folder"):
        check_output(tmp_path / "missing" / "model.json", force=True)


def test_write_replaces_whole_and_keeps_the_permissions(tmp_path):
    target = tmp_path / "calibration.json"
    write_text(target, "old\n")
    os.chmod(target, 0o640)
    write_text(target, "new\n")
    assert target.read_text() == "new\n" and (target.stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration.json"]  # no temporary left


def test_a_write_that_fails_for_room_leaves_the_old_file_and_no_temporary(tmp_path):
    """
    A write that fails for room leaves the old file and no temporary.

    RLIMIT_FSIZE makes the kernel refuse the write past 2000 bytes (EFBIG), as a full disk
    refuses it (ENOSPC): the model written before stays byte for byte.
    """
    target = tmp_path / "model.json"
    old = "x" * 5000 + "\n"
    target.write_text(old)
    script = textwrap.dedent(f"""
        import resource, signal, sys
        from tentacle_model.outputs import OutputError, write_text
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))
        try:
            write_text({str(target)!r}, "y" * 6000)
        except OutputError as error:
            print(error)
            sys.exit(3)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 3, done.stderr
    assert "model.json: not written" in done.stdout and "unchanged" in done.stdout
    assert target.read_text() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]
