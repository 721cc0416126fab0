"""The README: at most 250 lines, its "From Python" block runs as a doctest (and the getting-started
page holds the same block), and its commands exist with the flags it shows."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GETTING_STARTED = ROOT / "docs" / "getting-started.md"


def _python_blocks(text: str, heading: str) -> list[str]:
    section = text.split(f"## {heading}", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def _from_python_block() -> str:
    blocks = _python_blocks(README.read_text(), "From Python")
    assert len(blocks) == 1, "the From Python section holds one python block"
    return blocks[0]


def test_readme_is_a_landing_page() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    for words in ("the seed report", "the targets", "the issue's bar"):
        assert words not in text.lower(), words


def test_from_python_block_runs_as_a_doctest() -> None:
    block = _from_python_block()
    assert len(block.splitlines()) <= 25
    test = doctest.DocTestParser().get_doctest(block, {}, "README From Python", str(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 10 and result.failed == 0


def test_getting_started_holds_the_same_python_block() -> None:
    assert _python_blocks(GETTING_STARTED.read_text(), "From Python") == [_from_python_block()]


def _usage_lines() -> list[str]:
    section = README.read_text().split("## The commands", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```\n(.*?)```", section, flags=re.S)
    irlkit_blocks = [b for b in blocks if b.lstrip().startswith("irlkit ")]
    assert len(irlkit_blocks) == 1, "The commands section holds one block of irlkit commands"
    lines = []
    for raw in irlkit_blocks[0].strip().splitlines():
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
        # Rich reads the width from COLUMNS: at 80 a long flag is cut ("--replace-reco…").
        result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "200"})
        assert result.exit_code == 0, (line, result.output)
        shown = " ".join(result.output.replace("│", " ").split())
        for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", line):
            assert flag in shown, (line, flag)


def test_the_make_targets_the_readme_names_exist() -> None:
    makefile = (ROOT / "Makefile").read_text()
    section = README.read_text().split("## The commands", 1)[1].split("\n## ", 1)[0]
    targets = re.findall(r"^make ([a-z]+)", section, flags=re.M)
    assert {"run", "test", "docs"} <= set(targets)
    for target in targets:
        assert re.search(rf"^{target}:", makefile, flags=re.M), target
    assert re.search(r"^test: lint docs$", makefile, flags=re.M)
