"""The README's "From Python" block runs as a doctest."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _from_python_block() -> str:
    text = README.read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the From Python section holds one python block"
    return blocks[0]


def test_from_python_block_runs_as_a_doctest() -> None:
    block = _from_python_block()
    assert len(block.splitlines()) <= 25
    test = doctest.DocTestParser().get_doctest(block, {}, "README From Python", str(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 10 and result.failed == 0


def _usage_lines() -> list[str]:
    block = README.read_text().split("## The commands", 1)[1].split("```", 2)[1]
    lines = []
    for raw in block.strip().splitlines():
        for part in raw.split("#", 1)[0].split(" ; "):
            if part.strip():
                lines.append(part.strip())
    return lines


def test_the_commands_block_matches_the_help() -> None:
    """Every command of the README's "The commands" block exists and every flag it shows is in
    that command's --help (e.g. `irlkit activity analyze`, `--overwrite` on the run commands)."""
    from typer.testing import CliRunner

    from irlkit.cli import app

    lines = _usage_lines()
    assert len(lines) >= 10
    for line in lines:
        words = line.split()
        assert words[0] == "irlkit", line
        path = []
        for w in words[1:]:
            if w.startswith(("[", "-")) or not re.fullmatch(r"[a-z][a-z0-9-]*(\|[a-z0-9-]+)*", w):
                break
            path.append(w.split("|")[0])  # mountaincar|acrobot: the first stands for both
        result = CliRunner().invoke(app, [*path, "--help"], terminal_width=200)
        assert result.exit_code == 0, (line, result.output)
        shown = " ".join(result.output.replace("│", " ").split())
        for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", line):
            assert flag in shown, (line, flag)
