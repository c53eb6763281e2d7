"""Progress on a terminal and off it: plain lines when stderr is a pipe or a file."""

from __future__ import annotations

import io

from fuzzynav.progress import Progress, format_duration, phase


def test_off_a_terminal_it_prints_plain_lines() -> None:
    out = io.StringIO()  # not a terminal
    with Progress(10, "job", "trials", every_s=0.0, stream=out) as bar:
        bar.update(1, generation=1)
        bar.update(4, generation=2, best=1.25, mean=2.5)
    lines = out.getvalue().splitlines()
    assert lines[0] == "job: 0/10 trials (0%), elapsed 0s"
    assert lines[1] == "job: 1/10 trials (10%), generation 1, elapsed 0s"  # no pace yet
    assert lines[2].startswith("job: 4/10 trials (40%), generation 2, best 1.25, mean 2.5, "
                               "elapsed 0s, ETA ")
    assert lines[-1].startswith("job: 4/10 trials (40%)") and "\r" not in out.getvalue()


def test_lines_are_spaced_and_a_resumed_count_sets_no_pace() -> None:
    out = io.StringIO()
    bar = Progress(10, "job", "trials", initial=6, every_s=3600.0, stream=out)
    bar.update(7)
    bar.update(8)
    assert len(out.getvalue().splitlines()) == 1  # the first line only: the interval not over
    bar.close()
    assert out.getvalue().splitlines()[-1].startswith("job: 8/10 trials (80%)")
    assert Progress(5, "x", enabled=False, stream=out).line().startswith("x: 0/5")


def test_phases_say_when_they_start_and_end() -> None:
    out = io.StringIO()
    with phase("validation: 3 controllers x 6 scenarios", stream=out):
        pass
    assert out.getvalue().splitlines() == ["validation: 3 controllers x 6 scenarios ...",
                                           "validation: 3 controllers x 6 scenarios: done in 0s"]
    assert [format_duration(s) for s in (4.4, 380, 7500)] == ["4s", "6m20s", "2h05m"]


def test_the_eta_leaves_out_the_first_units_one_off_cost(monkeypatch) -> None:
    clock = [0.0]
    monkeypatch.setattr("fuzzynav.progress.time.monotonic", lambda: clock[0])
    bar = Progress(1001, "job", "trials", every_s=3600.0, stream=io.StringIO())
    clock[0] = 40.0  # trial 0 alone, with the kernels compiling
    bar.update(1)
    clock[0] = 50.0  # then 20 trials in 10 s
    bar.update(21)
    assert bar.line().endswith("elapsed 50s, ETA 8m10s")  # 980 trials at 0.5 s, not 39 min
