"""The import graph holds to the layers of DESIGN.md, and every module stays small.

An import counts wherever it is written, inside a function too, and so does a module
named in a string (imported by ``importlib``); an import for the type checker alone
(under ``if TYPE_CHECKING:``) does not run, and does not count. Layers, lowest first:
``energies``; ``assembly.core`` and ``assembly.solvers``; the domains (``spec``,
``piping``, ``fitting``, ``dynamics``, ``io``, ``viz``); ``assembly.pipeline``;
``assembly.cli``. A module imports only modules of its own layer or below, and no
module imports one that imports it back.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LARGEST = 600  # lines of one module

LAYERS = {
    "energies": 0,
    "assembly.core": 1,
    "assembly.solvers": 1,
    "assembly.spec": 2,
    "assembly.piping": 2,
    "assembly.fitting": 2,
    "assembly.dynamics": 2,
    "assembly.io": 2,
    "assembly.viz": 2,
    "assembly.pipeline": 3,
    "assembly.cli": 4,
}


def modules():
    """``{dotted name: path}`` of every module of ``assembly`` and ``energies``."""
    out = {}
    for top in ("assembly", "energies"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imported(path, name, known):
    """The project modules that the module ``name`` at ``path`` imports, anywhere in it."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    tree = ast.parse(path.read_text(), str(path))
    typing_only = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING")
        for inner in ast.walk(node)
    }
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            found.add(node.value)  # a module imported by its name (``importlib``)
    return {target for target in found if target in known and target != name}


def graph():
    known = modules()
    return {name: imported(path, name, known) for name, path in known.items()}


def layer(name):
    for prefix, rank in sorted(LAYERS.items(), key=lambda item: -len(item[0])):
        if name == prefix or name.startswith(prefix + "."):
            return rank
    return None


def cycles(edges):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(edges[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return out


def test_every_module_has_a_layer():
    unplaced = [name for name in modules() if layer(name) is None and name not in LAYERS_FREE]
    assert not unplaced


LAYERS_FREE = {"assembly", "assembly.__main__"}  # the package and ``python -m assembly``


def test_no_module_imports_one_that_imports_it_back():
    assert cycles(graph()) == []


def test_imports_point_down_the_layers():
    upward = [
        f"{name} -> {target}"
        for name, targets in graph().items()
        if name not in LAYERS_FREE
        for target in targets
        if layer(target) is not None and layer(target) > layer(name)
    ]
    assert upward == []


def test_nothing_outside_the_command_line_imports_it():
    outside = [
        f"{name} -> {target}"
        for name, targets in graph().items()
        if not name.startswith("assembly.cli") and name not in LAYERS_FREE
        for target in targets
        if target.startswith("assembly.cli")
    ]
    assert outside == []


@pytest.mark.parametrize("name", sorted(modules()))
def test_no_module_is_over_its_size(name):
    lines = len(modules()[name].read_text().splitlines())
    assert lines <= LARGEST, f"{name}: {lines} lines"


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_layers_of_nested_names():
    assert layer("assembly.dynamics.motion.plan") == 2
    assert layer("assembly.cli") == 4 and layer("energies.terms") == 0


def test_an_import_for_the_type_checker_alone_does_not_count(tmp_path):
    module = tmp_path / "typed.py"
    module.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from assembly.core import part\n"
        "from assembly.core import limits\n"
    )
    known = {"assembly.core.part", "assembly.core.limits", "typed"}
    assert imported(module, "typed", known) == {"assembly.core.limits"}
