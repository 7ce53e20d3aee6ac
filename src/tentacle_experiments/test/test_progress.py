"""Progress in a log: one line per quarter with elapsed time and ETA, "run k of N" in front."""

from tentacle_experiments import progress, run_of


def test_a_log_gets_a_line_per_quarter_with_the_run_and_an_eta(capsys):
    with run_of(3, 24):
        for k in range(101):
            progress("sine-120_gs", k / 100)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split()[5] for line in lines] == ["0", "25", "50", "75", "100"]
    assert all(line.strip().startswith("run 3 of 24: sine-120_gs") for line in lines)
    assert "ETA ?" in lines[0] and "ETA 00:00" in lines[-1]


def test_a_finished_label_is_said_once_then_starts_afresh_and_the_prefix_ends_with_its_block(
        capsys):
    with run_of(1, 2):
        progress("step-up_pid", 1.0)
        progress("step-up_pid", 1.0)  # a runner may end a label twice
    progress("step-up_pid", 0.0)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert lines[0].split()[:6] == ["run", "1", "of", "2:", "step-up_pid", "100"]
    assert lines[1].split()[:2] == ["step-up_pid", "0"]
