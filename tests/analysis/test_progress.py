"""Progress on stderr: a bar on a terminal, plain periodic lines elsewhere, nothing with --quiet."""

from __future__ import annotations

import io

from balsi.analysis.progress import Progress, SimulationProgress
from balsi.cli.main import main


class Clock:
    """A clock the test moves by hand (no waiting, no wall-clock assertions)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_batch_progress_off_a_terminal_writes_a_plain_line_every_interval():
    clock, buf = Clock(), io.StringIO()
    bar = Progress(10, desc="sweep", stream=buf, interval=10.0, clock=clock)
    for k in range(10):
        clock.now = 3.0 * (k + 1)  # one run every 3 s: lines at 0 s, then at 12, 24 s, and the end
        bar.update(1, failed=int(k == 4))
    bar.close()
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue()
    assert lines[0] == "sweep: 0/10 done, 0.00 run/s, ETA --, failed 0"
    assert lines[1].startswith("sweep: 4/10 done, 0.33 run/s, ETA 0m18s")
    assert lines[2].startswith("sweep: 8/10 done") and lines[2].endswith("failed 1")
    assert lines[-1].startswith("sweep: 10/10 done") and len(lines) == 5  # 0, 4, 8, 10 (update), 10 (close)


def test_batch_progress_on_a_terminal_redraws_one_line():
    buf = Terminal()
    with Progress(3, desc="runs", stream=buf, use_tqdm=False) as bar:
        bar.update(3)
    text = buf.getvalue()
    assert text.count("\n") == 1 and "\r" in text and "3/3" in text


def test_disabled_progress_writes_nothing():
    buf = io.StringIO()
    with Progress(3, stream=buf, enabled=False) as bar:
        bar.update(3)
    assert buf.getvalue() == ""


def test_simulation_progress_off_a_terminal():
    clock, buf = Clock(), io.StringIO()
    show = SimulationProgress("balsi run paper", stream=buf, interval=10.0, clock=clock)
    for step in range(0, 201):  # simulate calls it at most every 0.1 s of wall-clock time
        clock.now = step / 10
        show(step / 10, 20.0)
    lines = buf.getvalue().splitlines()
    assert lines[0] == "balsi run paper: t = 0 of 20 s (0%), 0m00s elapsed"
    assert lines[1] == "balsi run paper: t = 10 of 20 s (50%), 0m10s elapsed"
    assert lines[-1] == "balsi run paper: t = 20 of 20 s (100%), 0m20s elapsed, done"
    assert len(lines) == 3  # at 0 s, 10 s and the end


def test_simulation_progress_on_a_terminal_ends_a_stopped_line():
    buf = Terminal()
    show = SimulationProgress("run", stream=buf)
    show(0.0, 5.0)
    show(2.5, 5.0)
    show.close()  # a guard stopped the run at 2.5 s: the line still ends
    assert buf.getvalue() == "\rrun: t = 0 of 5 s\rrun: t = 2.5 of 5 s\n"


def test_balsi_run_reports_progress_on_a_non_terminal_stderr_and_not_with_quiet(tmp_path, capsys):
    args = ["run", "pendulum", "--set", "simulation.horizon=1", "--no-figures"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "balsi run pendulum: t = 0 of 1 s (0%)" in err and "t = 1 of 1 s (100%)" in err and "done" in err
    assert main([*args, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert "t = " not in capsys.readouterr().err  # (a warning may remain: no update within 1 s)


def test_balsi_paper_reports_both_runs(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--horizon", "1", "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "balsi paper: with identifier: t = 1 of 1 s (100%)" in err
    assert "balsi paper: without identifier: t = 1 of 1 s (100%)" in err


def test_sweep_progress_off_a_terminal_and_quiet(tmp_path, capsys):
    args = ["sweep", "pendulum", "--n", "2", "--set", "simulation.horizon=0.5", "--workers", "0", "--no-figures",
            "--vary", "controller.alpha=values(1, 2)"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "sweep: 0/4 done" in err and "sweep: 4/4 done" in err and "\r" not in err
    assert main([*args, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_balsi_compare_reports_each_controllers_run(tmp_path, capsys):
    assert main(["compare", "pendulum", "--out", str(tmp_path / "c"), "--set", "simulation.horizon=1"]) == 0
    err = capsys.readouterr().err
    for label in ("BaLSI", "Slotine–Li", "fixed CE"):
        assert f"balsi compare: {label}: t = 1 of 1 s (100%)" in err
    assert main(["compare", "pendulum", "--out", str(tmp_path / "d"), "--set", "simulation.horizon=1", "--quiet"]) == 0
    assert "t = " not in capsys.readouterr().err


def test_the_eta_counts_from_the_first_finished_runs_not_from_the_start():
    import io

    from balsi.analysis.progress import Progress

    now = [0.0]
    buf = io.StringIO()
    bar = Progress(10, desc="sweep", stream=buf, clock=lambda: now[0], interval=0.0)
    now[0] = 5.0
    bar.update(1, paced=False)   # a run simulated before the workers started: not the pace
    now[0] = 100.0               # the workers started and a shape compiled meanwhile
    bar.update(1)
    now[0] = 102.0
    bar.update(2)                # two more runs in 2 s: one a second
    assert bar.rate() == 1.0
    assert buf.getvalue().splitlines()[-1] == "sweep: 4/10 done, 1.00 run/s, ETA 0m06s, failed 0"
    bar.note("compiling the loop for this shape once (~8 s, cached in /x)")
    assert buf.getvalue().splitlines()[-1] == "sweep: compiling the loop for this shape once (~8 s, cached in /x)"


def test_the_eta_is_known_from_a_run_measured_before_the_batch_and_counts_the_workers_start():
    clock, buf = Clock(), io.StringIO()
    bar = Progress(10, desc="sweep", stream=buf, interval=10.0, clock=clock)
    clock.now = 1.0
    bar.update(1, paced=False)   # the first run, simulated before the workers started
    bar.expect(0.5, startup=3.0)   # 9 runs left at 0.5 s, after 3 s of starting workers
    assert buf.getvalue().splitlines()[-1] == "sweep: 1/10 done, 2.00 run/s, ETA 0m07s, failed 0"
    clock.now = 3.0
    bar._draw(force=True)
    assert "ETA 0m05s" in buf.getvalue().splitlines()[-1]   # 2 s of the start-up are over
    clock.now = 5.0
    bar.update(1)   # the workers' first run: from now on their own pace counts, not the start-up
    clock.now = 6.0
    bar.update(2)   # 2 runs in the 1 s since the workers' first: 2 run/s, 6 left
    bar._draw(force=True)
    assert buf.getvalue().splitlines()[-1] == "sweep: 4/10 done, 2.00 run/s, ETA 0m03s, failed 0"
