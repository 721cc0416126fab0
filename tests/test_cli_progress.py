"""Progress with counts, also when piped: one line every few seconds instead of a bar."""

from __future__ import annotations

import io
import re

from typer.testing import CliRunner

from irlkit._progress import PipedProgress, ProgressBar


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_piped_progress_prints_a_line_every_interval_with_the_counts() -> None:
    out = io.StringIO()
    clock = _Clock()
    bar = PipedProgress("episodes", 10, stream=out, interval=5.0, clock=clock)
    for _ in range(4):  # 0 s: the first step's line, then nothing within the interval
        bar.advance()
        clock.now += 1.0
    clock.now += 2.0  # 6 s after the first line
    bar.advance()
    for _ in range(5):
        bar.advance()
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines == [
        "episodes: 1/10 (10%), 0 s",
        "episodes: 5/10 (50%), 6 s",
        "episodes: 10/10 (100%) done, 6 s",
    ]


def test_piped_progress_without_a_total_counts() -> None:
    out = io.StringIO()
    bar = PipedProgress("iterations", stream=out, clock=_Clock())
    bar.advance(3, "iterations (phase 2)")
    bar.close()
    assert out.getvalue().splitlines() == ["iterations (phase 2): 3, 0 s"] * 2


def test_a_bar_on_a_pipe_is_the_piped_one_and_a_hidden_bar_writes_nothing() -> None:
    out = io.StringIO()
    bar = ProgressBar(True, "work", total=2, stream=out)
    bar.step()
    bar.step()
    bar.close()
    assert out.getvalue().splitlines()[-1] == "work: 2/2 (100%) done, 0 s"
    quiet = io.StringIO()
    hidden = ProgressBar(False, "work", total=2, stream=quiet)
    hidden.step()
    hidden.close()
    assert quiet.getvalue() == ""


def test_demos_generate_shows_its_steps_when_piped(tmp_path, monkeypatch) -> None:
    from irlkit.cli import app, experts

    monkeypatch.setattr(experts, "PROGRESS_STEPS", 1)
    out = tmp_path / "d.npz"
    result = CliRunner().invoke(
        app,
        ["demos", "generate", "mountaincar", "--expert", "heuristic", "--episodes", "3",
         "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if "time steps" in line]
    assert lines[0].startswith("heuristic expert, 3 episodes: time steps: 1/200 (0%)")
    assert re.fullmatch(r".*time steps: \d+/200 \(\d+%\)( done)?, \d+ s", lines[-1]), lines
    assert out.is_file()


def test_a_piped_stage_says_it_started_and_that_it_is_alive() -> None:
    import io
    import time

    from irlkit._progress import piped_stage

    out = io.StringIO()
    with piped_stage("planner model 15^4", out, interval=0.05):
        time.sleep(0.3)
    lines = out.getvalue().splitlines()
    assert lines[0] == "planner model 15^4 ..."
    assert len(lines) >= 3 and all(x.endswith("s so far") for x in lines[1:])
    n = len(lines)
    time.sleep(0.15)  # the heartbeat stops with the stage
    assert len(out.getvalue().splitlines()) == n


def test_an_experiment_stage_on_a_pipe_prints_lines_not_a_spinner(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import io
    import time

    import irlkit._progress as progress_mod
    from irlkit.experiments._sampled import Stages

    monkeypatch.setattr(progress_mod, "PIPED_INTERVAL", 0.05)
    st = Stages(progress=True)
    out = io.StringIO()
    st._console.file = out  # a pipe, not a terminal
    with st.stage("improved policies"):
        time.sleep(0.2)
    text = out.getvalue()
    assert text.startswith("improved policies ...\n") and "s so far" in text
    assert re.search(r"improved policies: \d+\.\d s", text)
    assert st.seconds["improved policies"] >= 0.2
