"""The table of tolerances: the relations between them, and no tolerance written elsewhere."""

import ast
import inspect
from pathlib import Path

import numpy as np

from energies import tolerances
from energies.tolerances import (
    ARMIJO,
    BLOCK_FLOOR,
    DAMPING_FLOOR,
    DEFAULT_TOLERANCE,
    GRADIENT_TOLERANCE,
    INITIAL_DAMPING,
    LEAST_RESIDUAL_LIMIT,
    LOCAL_TOLERANCE,
    MIN_DAMPING,
    MULTIPLIER_SIGN,
    PIVOT_LIFT,
    QP_TOLERANCE,
    RIGID_RELATIVE,
    SCALING_FLOOR,
    STATIONARY_TOLERANCE,
    TINY,
    residual_limit,
)

ROOT = Path(__file__).resolve().parents[2]
CHECKED = (
    "energies",
    "assembly/core",
    "assembly/solvers",
    "assembly/piping",
    "assembly/dynamics",
    "assembly/viz",
    "assembly/io",
    "assembly/pipeline",
    "assembly/cli",
    "assembly/fitting",
    "assembly/spec",
)  # folders whose modules write no tolerance of their own
TABLE = "energies/tolerances.py"
SMALLEST_PLAIN = 1e-2  # e-notation literals below this are tolerances unless listed below
NOT_TOLERANCES = {
    ("assembly/dynamics/motion/body.py", "DENSITY"),  # steel's density in kg/mm^3
    ("assembly/dynamics/motion/files.py", "NEWTON"),  # a unit: kg mm / s^2 in newtons
    ("assembly/solvers/escape.py", "DIFFERENCE"),  # a step of central differences
}


def test_residual_limit_of_the_default_tolerance():
    assert residual_limit(DEFAULT_TOLERANCE) == np.sqrt(DEFAULT_TOLERANCE)
    assert np.isclose(residual_limit(DEFAULT_TOLERANCE), 1e-5, rtol=1e-12)
    assert residual_limit(1e-20) == LEAST_RESIDUAL_LIMIT
    assert residual_limit(LEAST_RESIDUAL_LIMIT**2) == LEAST_RESIDUAL_LIMIT


def test_the_solvers_and_the_diagnostics_default_to_the_table():
    from assembly.core.analysis import diagnose
    from assembly.solvers.base import DEFAULTS

    assert DEFAULTS["tolerance"] == DEFAULT_TOLERANCE
    assert inspect.signature(diagnose).parameters["tolerance"].default == DEFAULT_TOLERANCE


def test_ordering_of_related_tolerances():
    assert GRADIENT_TOLERANCE < STATIONARY_TOLERANCE  # a stall is judged more loosely
    assert DAMPING_FLOOR < MIN_DAMPING < INITIAL_DAMPING
    assert SCALING_FLOOR < BLOCK_FLOOR < 1.0
    assert PIVOT_LIFT < LOCAL_TOLERANCE  # a lifted zero pivot still reads as free
    assert QP_TOLERANCE <= MULTIPLIER_SIGN  # a QP's own active set counts as settled
    assert 0.0 < ARMIJO < 0.5  # a Newton step of a quadratic is accepted whole
    assert np.finfo(float).tiny < TINY  # a normal number: dividing by it stays finite


def test_rigid_transforms_are_checked_as_numpy_allclose_does():
    assert inspect.signature(np.allclose).parameters["rtol"].default == RIGID_RELATIVE


def _constants(tree):
    """``(name, value node, next statement)`` of the module-level assignments."""
    body = tree.body
    for k, node in enumerate(body):
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
            if isinstance(target, ast.Name):
                yield target.id, node.value, body[k + 1] if k + 1 < len(body) else None


def test_every_tolerance_is_a_documented_positive_number():
    tree = ast.parse((ROOT / TABLE).read_text())
    constants = list(_constants(tree))
    assert len(constants) > 40
    for name, _, following in constants:
        value = getattr(tolerances, name)
        assert name.isupper() and isinstance(value, float) and 0.0 < value < 1.0, name
        documented = isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant)
        assert documented and isinstance(following.value.value, str), f"{name} has no docstring"


def _small_literals(path):
    """``(line, text)`` of the float literals below ``SMALLEST_PLAIN`` written in e-notation,
    except the module-level constants of ``NOT_TOLERANCES``."""
    text = path.read_text()
    tree = ast.parse(text)
    relative = path.relative_to(ROOT).as_posix()
    allowed = {
        id(value)
        for name, value, _ in _constants(tree)
        if (relative, name) in NOT_TOLERANCES and isinstance(value, ast.Constant)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            written = ast.get_source_segment(text, node) or ""
            small = "e" in written.lower() and abs(node.value) < SMALLEST_PLAIN
            if small and id(node) not in allowed:
                yield node.lineno, written


def test_no_tolerance_is_written_outside_the_table():
    found = [
        f"{path.relative_to(ROOT).as_posix()}:{line}: {written}"
        for folder in CHECKED
        for path in sorted((ROOT / folder).rglob("*.py"))
        if path.relative_to(ROOT).as_posix() != TABLE
        for line, written in _small_literals(path)
    ]
    assert not found, "tolerances to name in energies/tolerances.py:\n" + "\n".join(found)


def test_the_exceptions_are_still_there():
    for relative, name in NOT_TOLERANCES:
        tree = ast.parse((ROOT / relative).read_text())
        assert name in {n for n, _, _ in _constants(tree)}, (relative, name)
