"""Mutations of parsed documents (specs, manifests, reports) with hostile values, and
the property a solving run must keep (``outcome``). Used by ``hostile.py``, whose cases
``test_fuzz.py`` and ``scripts/fuzz.py`` run, and by ``test_fuzz.py``'s hypothesis test."""

import copy
import io
import json
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import rtoml
from hypothesis import strategies as st

HOSTILE_VALUES = [
    float("nan"),
    float("inf"),
    -float("inf"),
    1e300,
    -1e300,
    1e-300,
    0,
    -1,
    2**63 - 1,
    10_000_000,
    True,
    "",
    "x" * 300,
    "nowhere.stl",
    "a\x00b",
    [],
    [1, 2],
    ["mate"],
    {},
    {"a": 1},
    [[[[[[[[[[[]]]]]]]]]]],
    [float("nan")] * 3,
    [1e300, 0.0, 0.0],
]


def places(document, prefix=()):
    """Every path (tuple of keys and indices) to a value in a parsed document."""
    out = []
    items = document.items() if isinstance(document, dict) else enumerate(document)
    for key, value in items:
        out.append((*prefix, key))
        if isinstance(value, (dict, list)):
            out += places(value, (*prefix, key))
    return out


def _at(document, path):
    for key in path[:-1]:
        document = document[key]
    return document, path[-1]


def mutate(document, choose, integer):
    """A copy of a parsed document with one to three mutations: a value made hostile, a
    key dropped, an entry repeated up to 500 times, a key added. ``choose(values)`` picks
    one of a list, ``integer(low, high)`` a whole number in ``[low, high]``: drawn by
    hypothesis in the tests, by a seeded generator in ``scripts/fuzz.py``."""
    document = copy.deepcopy(document)
    for _ in range(integer(1, 3)):
        found = places(document)
        if not found:
            break
        holder, key = _at(document, choose(found))
        kind = choose(["value", "drop", "repeat", "add"])
        if kind == "value":
            holder[key] = copy.deepcopy(choose(HOSTILE_VALUES))
        elif kind == "drop":
            del holder[key]
        elif kind == "repeat" and isinstance(holder, list):
            holder.extend(copy.deepcopy([holder[key]]) * integer(1, 500))
        elif isinstance(holder, dict):
            added = choose(["extra", "samples", "max_seconds", "type"])
            holder[added] = copy.deepcopy(choose(HOSTILE_VALUES))
    return document


@st.composite
def mutated(draw, document):
    """``mutate`` as a hypothesis strategy."""
    return mutate(
        document,
        lambda values: draw(st.sampled_from(values)),
        lambda low, high: draw(st.integers(low, high)),
    )


def written(document, folder, name="spec.toml"):
    """The document as TOML file ``name`` in ``folder``; ``None`` where TOML cannot hold
    it (a NUL byte in a key, say)."""
    try:
        text = rtoml.dumps(document)
    except Exception:  # noqa: BLE001 - rtoml refuses some hostile values: nothing to test
        return None
    path = Path(folder) / name
    path.write_text(text)
    return path


def strict_json(text):
    """JSON text parsed, where it is standard JSON (no NaN or Infinity)."""

    def refuse(name):
        raise ValueError(f"not standard JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def outcome(status, err, out_folder):
    """The kind of a run's outcome, or an ``AssertionError`` naming what broke the
    property: exit 2 with one ``error:`` line and nothing written, or exit 0 or 1 with
    outputs that parse and rigid poses."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert status in (0, 1, 2), f"exit status {status}: {err}"
    if status == 2:
        assert len(lines) == 1 and lines[0].startswith("error: "), err
        assert not any(Path(out_folder).glob("*")), "a refused input wrote files"
        return "refused"
    assert not any(line.startswith("error") for line in lines), err
    for name in ("report.json", "poses.json"):
        if (Path(out_folder) / name).is_file():
            found = strict_json((Path(out_folder) / name).read_text())
            if name == "poses.json":
                for pose in found.values():
                    matrix = np.asarray(pose, dtype=float)
                    rotation = matrix[:3, :3]
                    assert np.isfinite(matrix).all(), "a pose is not finite"
                    assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6), "not rigid"
    return "solved" if status == 0 else "not solved"


def run_in_process(argv):
    """``(exit status, stderr)`` of ``assembly.cli.main.main(argv)`` in this process."""
    from assembly.cli import main as cli

    errors = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(errors):
        try:
            status = cli.main([str(a) for a in argv])
        except SystemExit as stop:  # the grammar refused the arguments
            status = stop.code if isinstance(stop.code, int) else 1
    return status, errors.getvalue()
