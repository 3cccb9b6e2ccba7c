"""Public functions are typed: the share of fully annotated ones, per package.

A public function or method is one whose name does not start with ``_`` (``__init__``
counts), defined at a module's top level or in a class there. It is fully annotated
where every parameter but ``self`` and ``cls`` and its return are.
"""

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("assembly", "energies")
CHECKED = (
    "energies",
    "assembly.core",
    "assembly.solvers",
    "assembly.piping",
    "assembly.dynamics",
    "assembly.viz",
    "assembly.io",
    "assembly.pipeline",
    "assembly.cli",
    "assembly.fitting",
    "assembly.spec",
)  # packages (and their subpackages) held to SHARE
SHARE = 0.9


def _public(tree):
    """The public functions of a module: ``(qualified name, node)``."""
    stack = [("", node) for node in tree.body]
    while stack:
        prefix, node = stack.pop()
        if isinstance(node, ast.ClassDef):
            stack.extend((f"{prefix}{node.name}.", child) for child in node.body)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if not node.name.startswith("_") or node.name == "__init__":
                yield f"{prefix}{node.name}", node


def _annotated(node, method):
    arguments = node.args
    positional = [*arguments.posonlyargs, *arguments.args]
    if method and positional and positional[0].arg in ("self", "cls"):
        positional = positional[1:]
    every = [*positional, *arguments.kwonlyargs, arguments.vararg, arguments.kwarg]
    return node.returns is not None and all(a.annotation is not None for a in every if a)


def survey():
    """``{package: (annotated names, unannotated names)}`` over ``FOLDERS``."""
    found = defaultdict(lambda: ([], []))
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            module = path.relative_to(ROOT).with_suffix("")
            package = ".".join(module.parent.parts)
            tree = ast.parse(path.read_text())
            for name, node in _public(tree):
                where = f"{'.'.join(module.parts)}.{name}:{node.lineno}"
                found[package][0 if _annotated(node, "." in name) else 1].append(where)
    return dict(found)


def _checked(package):
    return any(package == p or package.startswith(p + ".") for p in CHECKED)


def _share(groups):
    done = sum(len(g[0]) for g in groups)
    total = done + sum(len(g[1]) for g in groups)
    return done / total if total else 1.0


def test_public_functions_are_annotated():
    found = survey()
    lines = [
        f"{package:28s} {_share([g]):6.1%} of {len(g[0]) + len(g[1])}"
        for package, g in sorted(found.items())
    ]
    print("\n".join(["annotated public functions:", *lines]))  # noqa: T201 (shown by -rP)
    checked = [g for package, g in found.items() if _checked(package)]
    missing = sorted(name for package, g in found.items() if _checked(package) for name in g[1])
    assert _share(checked) >= SHARE, "\n".join(
        [f"{_share(checked):.1%} annotated, below {SHARE:.0%}", *lines, "unannotated:", *missing]
    )
