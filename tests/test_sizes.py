"""Sizes a reader can hold: no module of the package over 500 lines, no function over 100.

Every ``.py`` file under the package is read with ``ast``. A function's (or method's) length runs
from its first decorator (its ``def`` line when it has none) to its last line, docstring and
comments included: the lines a reader scrolls through. Nested functions are measured too, and
count inside their enclosing function as well.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import irlkit

ROOT = Path(irlkit.__file__).parent
#: The largest module, in lines (``wc -l``).
MAX_MODULE_LINES = 500
#: The largest function or method, in lines from its first decorator to its last line.
MAX_FUNCTION_LINES = 100


def function_lengths(source: str) -> list[tuple[str, int, int]]:
    """``(qualified name, first line, length in lines)`` of every function and method in
    ``source`` (a module's text), nested ones included; the first line is the first
    decorator's, or the ``def``'s."""
    found: list[tuple[str, int, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                last = child.end_lineno if child.end_lineno is not None else child.lineno
                found.append((prefix + child.name, first, last - first + 1))
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return found


def size_problems(path: Path, root: Path = ROOT) -> list[str]:
    """Every way the module at ``path`` breaks the limits, one line each naming the module
    (relative to ``root``'s parent), the function and its first line; empty when it keeps them."""
    text = path.read_text(encoding="utf-8")
    name = path.relative_to(root.parent).as_posix()
    problems = []
    n_lines = len(text.splitlines())
    if n_lines > MAX_MODULE_LINES:
        problems.append(f"{name}: {n_lines} lines (at most {MAX_MODULE_LINES})")
    for qualname, first, length in function_lengths(text):
        if length > MAX_FUNCTION_LINES:
            problems.append(
                f"{name}:{first}: {qualname} is {length} lines (at most {MAX_FUNCTION_LINES})"
            )
    return problems


def modules(root: Path = ROOT) -> list[Path]:
    """Every ``.py`` file under ``root``, sorted."""
    return sorted(root.rglob("*.py"))


def test_the_package_has_modules() -> None:
    # a walk that finds nothing would pass vacuously
    found = {p.relative_to(ROOT).as_posix() for p in modules()}
    assert "__init__.py" in found
    assert "irl/sampled_solver.py" in found
    assert len(found) > 50


def test_no_module_over_500_lines_and_no_function_over_100() -> None:
    problems = [line for path in modules() for line in size_problems(path)]
    assert not problems, "over the size limits:\n" + "\n".join(problems)


def _write(tmp_path: Path, name: str, text: str) -> Path:
    pkg = tmp_path / "pkg"
    pkg.mkdir(exist_ok=True)
    path = pkg / name
    path.write_text(text, encoding="utf-8")
    return path


def _function(name: str, body_lines: int, decorators: int = 0, indent: str = "") -> str:
    head = "".join(f"{indent}@dec{i}\n" for i in range(decorators))
    body = "".join(f"{indent}    x = {i}\n" for i in range(body_lines))
    return f"{head}{indent}def {name}():\n{body}"


@pytest.mark.parametrize(
    ("body", "decorators", "expected"),
    [(99, 0, 100), (100, 0, 101), (97, 2, 100), (98, 2, 101)],
)
def test_a_function_is_measured_from_its_first_decorator(
    body: int, decorators: int, expected: int
) -> None:
    source = "import x\n\n" + _function("f", body, decorators)
    [(name, first, length)] = function_lengths(source)
    assert (name, first, length) == ("f", 3, expected)


def test_the_limits_name_the_module_the_function_and_its_line(tmp_path: Path) -> None:
    root = tmp_path / "pkg"
    ok = _write(tmp_path, "ok.py", _function("short", 99))
    assert size_problems(ok, root) == []
    method = "class C:\n    x = 1\n\n" + _function("long", 100, decorators=1, indent="    ")
    bad = _write(tmp_path, "bad.py", method)
    assert size_problems(bad, root) == ["pkg/bad.py:4: C.long is 102 lines (at most 100)"]
    nested = "def outer():\n" + _function("inner", 101, indent="    ")
    problems = size_problems(_write(tmp_path, "nested.py", nested), root)
    assert problems == [
        "pkg/nested.py:1: outer is 103 lines (at most 100)",
        "pkg/nested.py:2: outer.inner is 102 lines (at most 100)",
    ]
    async_fn = "async " + _function("a", 100).lstrip()
    assert size_problems(_write(tmp_path, "a.py", async_fn), root) == [
        "pkg/a.py:1: a is 101 lines (at most 100)"
    ]


def test_a_module_over_500_lines_is_named(tmp_path: Path) -> None:
    root = tmp_path / "pkg"
    at_limit = _write(tmp_path, "at.py", "x = 1\n" * 500)
    assert size_problems(at_limit, root) == []
    over = _write(tmp_path, "over.py", "x = 1\n" * 501)
    assert size_problems(over, root) == ["pkg/over.py: 501 lines (at most 500)"]
