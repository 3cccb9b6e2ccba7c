"""Assembly spec files (TOML, see SPEC.md): reading and checking (``reading``), then
building the problem (``building``), with the error type and checks they share
(``checker``)."""

from assembly.spec.building import Placement, build_problem
from assembly.spec.checker import Checker, SpecError, read_toml, suggestion
from assembly.spec.reading import Constraint, Spec, load_spec

__all__ = [
    "Checker",
    "Constraint",
    "Placement",
    "Spec",
    "SpecError",
    "build_problem",
    "load_spec",
    "read_toml",
    "suggestion",
]
