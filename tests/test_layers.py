"""The package's layers: no import circle, and no import from a later layer to an earlier one.

Every ``import`` and ``from ... import`` of ``irlkit`` modules is read with ``ast``, including the
imports inside functions (a lazy import is still a dependency). The layers follow the data flow:

    envs, mdp, data -> features -> rewards -> values -> planning -> improve
    -> policies, cloning, experts, reinforce -> irl -> evaluation, metrics, tasks
    -> activity, experiments -> bench -> runs -> cli

A module may import from its own layer and from the layers before it. ``irlkit`` (the root
package), ``_io``, ``_compiled``, ``_arrays``, ``_progress``, ``_run_folder`` and ``plots`` are
utilities any module may import; they import only each other. Inside ``activity`` its own
sub-order holds as well.

A string constant that is exactly the name of an ``irlkit`` module counts as an import of it
(unless the module is inside it): ``runs.EXPERIMENTS`` loads the experiments by such names. The
root package's table of lazily loaded public names is the exception: it is the facade over every
layer, and the modules that import the root package take only its ``__version__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import irlkit

ROOT = Path(irlkit.__file__).parent

#: Layer of each module by its longest matching prefix, in the order of the data flow.
LAYERS: dict[str, int] = {
    "irlkit.envs": 0,
    "irlkit.mdp": 0,
    "irlkit.data": 0,
    "irlkit.features": 1,
    "irlkit.rewards": 2,
    "irlkit.values": 3,
    "irlkit.planning": 4,
    "irlkit._planning_kernels": 4,
    "irlkit._rollout_kernels": 4,
    "irlkit.improve": 5,
    "irlkit._improve_kernels": 5,
    "irlkit.policies": 6,
    "irlkit.cloning": 6,
    "irlkit.experts": 6,
    "irlkit.reinforce": 6,
    "irlkit.irl": 7,
    "irlkit.evaluation": 8,
    "irlkit.metrics": 8,
    "irlkit.tasks": 8,
    "irlkit.activity": 9,
    "irlkit.experiments": 9,
    "irlkit.bench": 10,
    "irlkit.runs": 11,
    "irlkit.cli": 12,
}

#: Utilities usable from any layer.
UTILITIES = frozenset(
    {
        "irlkit",
        "irlkit._io",
        "irlkit._compiled",
        "irlkit._arrays",
        "irlkit._memory",
        "irlkit._progress",
        "irlkit._run_folder",
        "irlkit.plots",
    }
)

#: The sub-order inside ``activity``: reading the export and the categories, the timeline, the
#: model, the personas and the counts (evidence), the fit and its intervals, the summary, the
#: analysis (the pipeline), the report. A module of ``activity`` not named here (a new
#: one) is checked for circles and against the outer layers only.
ACTIVITY_ORDER: dict[str, int] = {
    "irlkit.activity.export": 0,
    "irlkit.activity.categories": 0,
    "irlkit.activity.timeline": 1,
    "irlkit.activity.model": 2,
    "irlkit.activity.personas": 3,
    "irlkit.activity.evidence": 3,
    "irlkit.activity.fit": 4,
    "irlkit.activity.summary": 5,
    "irlkit.activity.analysis": 6,
    "irlkit.activity.report": 7,
    "irlkit.activity": 8,
}

#: Imports that break the rules today and are allowed until another change removes them, as
#: ``(importer, imported)``. Empty: none does.
EXCEPTIONS: frozenset[tuple[str, str]] = frozenset()


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The ``irlkit`` modules ``path`` imports, at any depth of its code, and those it names in
    a string constant (an import by name, as ``importlib.import_module`` takes)."""
    deps: set[str] = set()
    facade = path == ROOT / "__init__.py"
    me = _module_name(path) if path.is_relative_to(ROOT) else ""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            # A package that holds the module (a resource anchor) is loaded before it anyway.
            if node.value in modules and not facade and not me.startswith(node.value + "."):
                deps.add(node.value)
        elif isinstance(node, ast.Import):
            deps.update(a.name for a in node.names if a.name.split(".")[0] == "irlkit")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] != "irlkit":
                continue
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                # ``from pkg import submodule`` depends on the submodule; any other name on pkg.
                deps.add(sub if sub in modules else node.module)
    return deps


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = _imports(path, modules) - {name}
        unknown = deps - set(modules)
        assert not unknown, f"{name} imports modules that do not exist: {sorted(unknown)}"
        graph[name] = deps
    return graph


def _rank(name: str, table: dict[str, int]) -> int | None:
    best = None
    for prefix, rank in table.items():
        if name == prefix or name.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return None if best is None else best[1]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle through each strongly connected component of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def test_every_module_has_a_layer() -> None:
    missing = [m for m in _graph() if m not in UTILITIES and _rank(m, LAYERS) is None]
    assert not missing, f"modules without a layer (add them to LAYERS): {missing}"


def test_no_import_circle() -> None:
    cycles = _cycles(_graph())
    assert not cycles, "import circles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_no_import_from_a_later_layer() -> None:
    bad = _against_the_layers(_graph())
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def _against_the_layers(graph: dict[str, set[str]]) -> list[str]:
    """Every import of ``graph`` from a later layer (or a utility importing a non-utility)."""
    bad = []
    for importer, deps in sorted(graph.items()):
        for imported in sorted(deps):
            if (importer, imported) in EXCEPTIONS:
                continue
            if importer in UTILITIES:
                if imported not in UTILITIES:
                    bad.append(f"utility {importer} imports {imported}")
                continue
            if imported in UTILITIES:
                continue
            a, b = _rank(importer, LAYERS), _rank(imported, LAYERS)
            if a is not None and b is not None and b > a:
                bad.append(f"{importer} (layer {a}) imports {imported} (layer {b})")
            if importer.startswith("irlkit.activity") and imported.startswith("irlkit.activity"):
                ra, rb = _rank(importer, ACTIVITY_ORDER), _rank(imported, ACTIVITY_ORDER)
                if importer in ACTIVITY_ORDER and imported in ACTIVITY_ORDER:
                    assert ra is not None and rb is not None
                    if rb > ra:
                        bad.append(f"{importer} imports the later {imported} (activity order)")
    return bad


@pytest.mark.parametrize(
    ("graph", "expected"),
    [
        ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
        ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, [["a", "b", "c"]]),
    ],
)
def test_the_circle_finder_finds_circles(
    graph: dict[str, set[str]], expected: list[list[str]]
) -> None:
    assert _cycles(graph) == expected


def test_lazy_imports_count(tmp_path: Path) -> None:
    """An import inside a function is a dependency too."""
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from irlkit.values import horizon_for\n    import irlkit.mdp\n")
    assert _imports(src, _modules()) == {"irlkit.values", "irlkit.mdp"}


def test_import_strings_count(tmp_path: Path) -> None:
    """A module named in a string (loaded with importlib) is a dependency too."""
    src = tmp_path / "m.py"
    src.write_text('TABLE = {"x": ("irlkit.values", "TD0")}\nDOC = "irlkit.values is not this"\n')
    assert _imports(src, _modules()) == {"irlkit.values"}


def test_runs_depends_on_the_experiments_it_loads() -> None:
    """``runs`` loads the experiments through import strings: the graph sees those edges, so a
    module below the experiments that imports ``runs`` imports a later layer."""
    graph = _graph()
    assert {"irlkit.experiments.mountaincar", "irlkit.experiments.acrobot"} <= graph["irlkit.runs"]
    upward = {**graph, "irlkit.evaluation": graph["irlkit.evaluation"] | {"irlkit.runs"}}
    assert _against_the_layers(upward) == [
        "irlkit.evaluation (layer 8) imports irlkit.runs (layer 11)"
    ]
    circle = {**graph, "irlkit.experiments.gym": graph["irlkit.experiments.gym"] | {"irlkit.runs"}}
    assert any("irlkit.runs" in c and "irlkit.experiments.gym" in c for c in _cycles(circle))
