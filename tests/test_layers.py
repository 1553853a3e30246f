"""The repository's import graph: no arrow from a lower layer to a higher one, no circle of modules."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("envs_jax", "importjax", "experiments", "benchmarks")
# docs/architecture.md, lowest first: a module imports from its own layer and those below it only.
LAYERS = (
    ("envs_jax",),
    # The package's __init__ names its exports as strings and loads them on first use: it imports none.
    ("importjax", "importjax.errors"),
    ("importjax.networks",),
    # A family's episodes under one policy, drawn: one run's business, nothing of sweeps or files.
    ("importjax.systems", "importjax.render"),
    ("importjax.sweeps",),
    ("importjax.io",),
    ("importjax.paper",),
    ("importjax.cli", "importjax.__main__"),
    ("experiments", "benchmarks"),  # scripts over the library, run as `python -m experiments.NAME`
)


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST, modules: set[str]) -> set[str]:
    """The project's modules a module imports, at its top or inside functions alike."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"a relative import of {node.module!r}: the layers are read by name"
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    found = set()
    for name in names:
        while name and name not in modules:  # `from a.b import c`: the module a.b.c, else a.b
            name = name.rpartition(".")[0]
        if name:
            found.add(name)
    return found


def import_graph() -> dict[str, set[str]]:
    paths = [p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))]
    modules = {module_name(p): p for p in paths}
    graph = {name: imported(ast.parse(path.read_text()), set(modules)) for name, path in modules.items()}
    return {name: targets - {name} for name, targets in graph.items()}


def layer(module: str) -> int | None:
    matches = [
        (len(prefix), rank)
        for rank, prefixes in enumerate(LAYERS)
        for prefix in prefixes
        if module == prefix or module.startswith(prefix + ".")
    ]
    return max(matches)[1] if matches else None


def upward_arrows(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets if layer(b) > layer(a))


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while not component or component[-1] != node:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_every_module_has_a_layer():
    graph = import_graph()
    assert {"importjax.errors", "importjax.io.directory", "envs_jax.core"} <= set(graph)
    assert [m for m in graph if layer(m) is None] == []


def test_no_import_runs_from_a_lower_layer_to_a_higher_one():
    assert upward_arrows(import_graph()) == []


def test_no_modules_import_each_other_in_a_circle():
    assert circles(import_graph()) == []


def test_the_checks_see_an_upward_arrow_and_a_circle():
    graph = {"importjax.io.files": {"importjax.paper.presets"}, "importjax.paper.presets": set()}
    assert upward_arrows(graph) == ["importjax.io.files -> importjax.paper.presets"]
    source = "def f():\n    from importjax.paper.presets import PRESETS\n"
    assert imported(ast.parse(source), {"importjax.paper.presets"}) == {"importjax.paper.presets"}
    ring = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(ring) == [["a", "b", "c"]]
