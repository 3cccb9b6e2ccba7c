"""Report and pose files: the text of ``report.json`` and ``poses.json``."""

import json
import math
from collections.abc import Sequence

import numpy as np


def poses_json(names: Sequence[str], world_from_part: np.ndarray | Sequence[np.ndarray]) -> str:
    """``{"part": 4x4 list}`` text of ``world_from_part (P, 4, 4)``, a part per line."""
    if not names:
        return "{}\n"
    matrices = json.dumps(np.asarray(world_from_part, dtype=float).tolist(), allow_nan=False)
    rows = matrices[3:-3].split("]], [[")  # one C call; numbers hold no brackets
    body = ",\n".join(map("  {}: [[{}]]".format, map(json.dumps, names), rows))
    return "{\n" + body + "\n}\n"


def report_json(report: dict) -> str:
    """The report as standard JSON text, indented: a key per line, and a list of tables
    (the constraints, the cut list) a table per line. A number that is not finite is
    written as ``null``, and its place listed under ``non_finite``."""
    places: list[str] = []
    report = {key: _finite(value, key, places) for key, value in report.items()}
    if places:
        report["non_finite"] = places
    return _text(report, "") + "\n"


def _text(value: object, indent: str) -> str:
    """JSON of ``value``: a table on several lines where it holds tables or lists of them,
    a list of tables one table a line, anything else on one line."""
    inner = indent + "  "
    if isinstance(value, dict) and value and (indent == "" or any(map(_nested, value.values()))):
        body = ",\n".join(f"{inner}{json.dumps(k)}: {_text(v, inner)}" for k, v in value.items())
        return "{\n" + body + "\n" + indent + "}"
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        body = ",\n".join(inner + json.dumps(v, allow_nan=False) for v in value)
        return "[\n" + body + "\n" + indent + "]"
    return json.dumps(value, allow_nan=False)


def _nested(value: object) -> bool:
    return isinstance(value, dict | list) and any(isinstance(v, dict | list) for v in value)


def _finite(value, where, places):
    """``value`` with each non-finite number replaced by ``None`` (its place appended to
    ``places``); numpy scalars and arrays become Python numbers and lists."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        places.append(where)
        return None
    if isinstance(value, dict):
        return {k: _finite(v, f"{where}.{k}", places) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v, f"{where}[{i}]", places) for i, v in enumerate(value)]
    return value
