"""The cut list and bill of materials of the parts made of a kind (SPEC, "Parameterized
parts"): ``cutlist.csv`` and ``bom.csv``, and the same rows for ``report.json``.

A pipe's ``length`` is the length solved for with every free parameter continuous,
``cut_length`` the one to cut: rounded to its step, or as the rounded solve left a
field-fit part (the same where the length is given as a number); an elbow has its
``angle`` (degrees, as cut) and no length. Lengths in millimetres.
"""

import csv
import io
from collections.abc import Iterable, Sequence
from typing import Any

from assembly.core.part import Part

CUTLIST_COLUMNS = ("part", "kind", "size", "schedule", "length", "cut_length", "angle", "field_fit")
BOM_COLUMNS = ("kind", "size", "schedule", "count", "total_length")


def cutlist(parts: Iterable[Part]) -> list[dict[str, Any]]:
    """A row (dict by ``CUTLIST_COLUMNS``) per part made of a kind, in part order."""
    rows = []
    for part in parts:
        made = part.catalogue
        if made is None:
            continue
        pipe = made["kind"] == "pipe"
        rows.append(
            {
                "part": part.name,
                "kind": made["kind"],
                "size": made["size"],
                "schedule": made["schedule"],
                "length": _shown(made.get("solved", made["length"])) if pipe else None,
                "cut_length": _shown(made["length"]) if pipe else None,
                "angle": None if pipe else _shown(made["angle"]),
                "field_fit": made["field_fit"],
            }
        )
    return rows


def _shown(value):
    """A length or angle to a millionth: no roundoff digits in the files."""
    return round(float(value), 6)


def bill_of_materials(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """A row (dict by ``BOM_COLUMNS``) per kind, size and schedule of the cut list rows:
    their count and the total cut length of pipe (``None`` for elbows)."""
    groups = {}
    for row in rows:
        key = (row["kind"], row["size"], row["schedule"])
        count, total = groups.get(key, (0, None))
        if row["cut_length"] is not None:
            total = (total or 0.0) + row["cut_length"]
        groups[key] = (count + 1, total)
    return [
        dict(zip(BOM_COLUMNS, (*key, count, total), strict=True))
        for key, (count, total) in groups.items()
    ]


def csv_text(rows: Iterable[dict[str, Any]], columns: Sequence[str]) -> str:
    """CSV text with a header row; ``None`` as an empty field."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row[c] is None else row[c] for c in columns])
    return out.getvalue()
