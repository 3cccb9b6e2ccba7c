"""The summary lines of ``run`` and ``check``, and the pictures' labels, from a report."""

from assembly.core.analysis import Finding
from assembly.pipeline.summary import LISTED, listed, plural
from assembly.spec.building import Placement
from assembly.spec.reading import Spec

SIDES = ("a", "b", "point", "surface", "part", "target")  # the keys naming a constraint's sides


def run_lines(report: dict) -> list[str]:
    """What ``run`` prints: status, energies, iterations and time; the worst constraint;
    the freedoms left; the snapped mates; the parts tied to nothing; the cut list."""
    worst = max(report["constraints"], key=lambda c: c["residual"], default=None)
    lines = [
        f"{report['name']}: {report['status']} ({report['method']}), energy "
        f"{report['initial_energy']:.3e} -> {report['energy']:.3e}, "
        f"{report['iterations']} iterations, {report['seconds']:.3f} s"
        + (f"; {report['message']}" if "time limit" in report.get("message", "") else ""),
    ]
    if worst is not None:
        sides = " ".join(str(worst[k]) for k in SIDES if k in worst)
        lines.append(f"worst constraint: {worst['type']} {sides}: residual {worst['residual']:.2e}")
    lines += freedom_lines(report)
    if "unmatched_ports" in report:
        snapped = [f"{m['a']}-{m['b']}" for m in report["snapped"]]
        lines.append(
            f"snapped {plural(len(snapped), 'mate')}" + (": " if snapped else "") + listed(snapped)
        )
        unmatched = report["unmatched_ports"]
        if unmatched:
            lines.append(f"{plural(len(unmatched), 'port')} unmatched: {listed(unmatched)}")
    if report["unconnected"]:
        lines.append("connected to nothing: " + ", ".join(report["unconnected"]))
    if "parameters" in report:
        lines += parameter_lines(report["parameters"])
    return lines


def freedom_lines(report: dict) -> list[str]:
    """The freedoms left: their count, the free rolls, each part's, the parameters'."""
    total = report["dof_total"] or 0
    if not total:
        return []
    rolls = report["free_rolls"]
    lines = [
        f"{plural(total, 'degree')} of freedom left"
        + (
            f", {plural(len(rolls), 'free roll')} (mates without twist): {listed(rolls)}"
            if rolls
            else ""
        )
    ]
    described = report["dof_description"]
    lines += [f"  {line}" for line in described[:LISTED]]
    if len(described) > LISTED:
        lines.append(f"  and {len(described) - LISTED} more parts (report.json lists them)")
    if report["free_parameters"]:
        lines.append(
            f"  parameters the constraints leave free: {', '.join(report['free_parameters'])}"
        )
    return lines + sliding_line(total - sum(report["dof"].values()) - report["parameter_dof"])


def sliding_line(count: int) -> list[str]:
    """The line for freedoms of no part's pose: the sliding surface parameters."""
    if count <= 0:
        return []
    return [f"  {count} of sliding surface parameters (a contact point moves on its surface)"]


def parameter_lines(parameters: dict) -> list[str]:
    """The lines on solved parameters: bounds held, misfit, and the cut list."""
    lines = []
    for entry in parameters["solved"]:
        if entry["bound"]:
            lines.append(
                f"{entry['parameter']} is at its {entry['bound']}, "
                f"{entry['bound_value']:g} {entry['unit']}"
            )
    misfit = parameters["misfit"]
    if misfit is not None:
        lines.append(f"rounding to the steps leaves a misfit of {misfit:.3g}")
    if parameters["free_to_close"]:
        lines.append(
            f"drop the step of {parameters['free_to_close']} (or mark its part field_fit) "
            "to close it"
        )
    elif misfit is not None and parameters["closes"] is False:
        lines.append("no one rounded parameter left unrounded closes it")
    rows = parameters["cutlist"]
    lines.append("cut list:")
    for row in rows[:LISTED]:
        if row["kind"] == "pipe":
            cut = f"cut {row['cut_length']:.1f} mm"
            if row["cut_length"] != row["length"]:
                cut += f" (solved {row['length']:.3f})"
        else:
            cut = f"{row['angle']:.2f} deg"
        fit = ", field fit" if row["field_fit"] else ""
        lines.append(
            f"  {row['part']}: {row['kind']} NPS {row['size']} sch {row['schedule']}, {cut}{fit}"
        )
    if len(rows) > LISTED:
        lines.append(f"  and {len(rows) - LISTED} more (cutlist.csv lists them)")
    return lines


def captions(report: dict) -> dict[str, str] | bool:
    """Pictures' labels: every part's name (``True``), and for the parts of a kind their
    cut."""
    out = {}
    for row in report.get("parameters", {}).get("cutlist", []):
        if row["kind"] == "pipe":
            fit = ", field fit" if row["field_fit"] else ""
            out[row["part"]] = f"{row['part']}: {row['cut_length']:.1f} mm{fit}"
        else:
            out[row["part"]] = f"{row['part']}: {row['angle']:.2f} deg"
    return out or True


def feature_lines(spec: Spec) -> list[str]:
    """A line per group of parts with the same features: their ports, points, surfaces."""
    groups: dict[tuple, list[str]] = {}
    for part in spec.parts:
        key = (tuple(part.ports), tuple(part.points), tuple(sorted({*part.surfaces, "mesh"})))
        groups.setdefault(key, []).append(part.name)
    lines = ["features (ports, points, surfaces):"]
    for (ports, points, surfaces), names in groups.items():
        who = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        kinds = [
            f"{label} {', '.join(found)}"
            for label, found in (("ports", ports), ("points", points), ("surfaces", surfaces))
            if found
        ]
        lines.append(f"  {who}: " + "; ".join(kinds))
    return lines


def constraint_label(spec: Spec, placement: Placement, finding: Finding) -> str:
    """``constraints[i] type`` of the constraint a diagnostic finding is about."""
    instance = placement.constraint_of[finding.binding][finding.instance]
    constraint = spec.constraints[instance]
    return f"{constraint.where} {constraint.type}"
