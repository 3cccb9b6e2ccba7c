"""Assembly spec files (TOML, see SPEC.md): reading and checking (``reading``), then
building the problem (``building``), with the error type and checks they share
(``checker``)."""

from assembly.core.errors import InputError
from assembly.spec.building import Placement, build_problem
from assembly.spec.checker import Checker, read_toml, suggestion
from assembly.spec.constraints import Constraint
from assembly.spec.reading import Spec, load_spec

__all__ = [
    "Checker",
    "Constraint",
    "Placement",
    "Spec",
    "InputError",
    "build_problem",
    "load_spec",
    "read_toml",
    "suggestion",
]
