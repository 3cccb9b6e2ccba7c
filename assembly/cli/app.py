"""The ``assemble`` command: run, check, view and demo (see SPEC.md).

Exit status: 0 converged, 1 solved with some constraint unsatisfied, 2 bad input
(one line ``error: <file>: <where>: <what>`` on stderr, nothing written), 3 an internal
error (one line; ``--debug`` shows the traceback), 130 interrupted (``main``).
"""

import argparse
import contextlib
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from assembly.core.analysis import diagnose
from assembly.core.elimination import NotFactored, unconnected
from assembly.core.errors import InputError, shown_path
from assembly.core.interrupts import watch_interrupts
from assembly.core.limits import (
    MAX_ITERATIONS,
    MAX_MAGNITUDE,
    MAX_SAMPLES,
    MIN_SAMPLES,
    file_problem,
)
from assembly.io.outputs import (
    WRITTEN,
    FolderBusy,
    fresh_folder,
    poses_json,
    release_folders,
    report_json,
    write_atomic,
    write_outputs,
)
from assembly.piping.cutlist import (
    BOM_COLUMNS,
    CUTLIST_COLUMNS,
    bill_of_materials,
    csv_text,
    cutlist,
)
from assembly.piping.pcf import pcf_text
from assembly.piping.rounding import solve_rounded, solved_parts
from assembly.solvers import get_solver, method_names, time_limit
from assembly.solvers.nlopt_adapter import NloptSolver
from assembly.spec import build_problem, load_spec
from assembly.spec.snap import TWIST_STEP_DEG, snap_mates, unmatched_ports
from assembly.viz.pictures import VIEWS

MESHES = Path(__file__).resolve().parents[2] / "meshes"


LISTED = 10  # parts with freedoms named in the summary


def _method(spec, override):
    name = override or spec.solver.get("method", "newton")
    where = "--method" if override else "solver.method"
    try:
        return name, get_solver(name), where
    except ValueError as error:
        raise InputError(spec.path, where, str(error)) from None


def _check_hard(spec, problem, solver, name, where):
    hard = [c for c in spec.constraints if c.hard]
    if not hard:
        return
    try:
        if isinstance(solver, NloptSolver):
            solver.check_hard(problem)
        elif not solver.takes_hard:
            raise ValueError(
                f"method {name!r} cannot take hard constraints; use 'sqp' or nlopt:LD_SLSQP"
            )
    except ValueError as error:
        raise InputError(spec.path, f"{hard[0].where}.hard", str(error)) from None


class Stages:
    """Progress on stderr: a line for every stage that took over a second."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream

    @contextlib.contextmanager
    def __call__(self, what):
        began = time.perf_counter()
        yield
        seconds = time.perf_counter() - began
        if seconds > 1.0:
            print(f"{what}: {seconds:.1f} s", file=self.stream, flush=True)


def prepare(spec_path, method=None, snap=None, stages=None):
    """Load, snap and build; every failure is a InputError."""
    stages = stages or Stages()
    with stages(f"read {spec_path}"):
        spec = load_spec(spec_path)
    name, solver, where = _method(spec, method)
    if snap is not None and not (math.isfinite(snap) and 0 <= snap <= MAX_MAGNITUDE):
        raise InputError(spec_path, "--snap", f"expected a distance of 0 or more, got {snap}")
    distance = snap if snap is not None else spec.solver.get("snap", 0.0)
    step = spec.solver.get("snap_twist", TWIST_STEP_DEG)
    for entry, place in snap_mates(spec, distance, step) if distance > 0 else []:
        spec.add(entry, place, snapped=True)
    spec.solver["snap"] = distance  # the distance in effect, for the report
    with stages(f"built {len(spec.parts)} parts and {len(spec.constraints)} constraints"):
        problem, placement = build_problem(spec)
    _check_hard(spec, problem, solver, name, where)
    return spec, problem, placement, name


def _progress(stream):
    """A solver callback: each iteration's number, energy and gradient, once the solve has
    taken a second, at most four lines a second."""
    start = time.perf_counter()
    last = [start]
    count = [0]

    def callback(record):
        count[0] += 1
        now = time.perf_counter()
        if now - start > 1.0 and now - last[0] > 0.25:
            print(
                f"  iteration {count[0]}: energy {record.energy:.3e}  "
                f"gradient {record.gradient_norm:.2e}",
                file=stream,
                flush=True,
            )
            last[0] = now
        return False

    return callback


def frames_progress(path, stream=sys.stderr):
    """A ``progress(done, total)`` callback for animations: a line at each quarter."""

    def progress(done, total):
        if done == total or done % max(1, total // 4) == 0:
            print(f"animating {path}: {done}/{total} frames", file=stream, flush=True)

    return progress


def rendering(path, stream=sys.stderr):
    print(f"rendering {path}", file=stream, flush=True)


def output_folder(path):
    """The output folder, made and cleared of an earlier run's files; a InputError where
    it cannot be."""
    try:
        return fresh_folder(path)
    except FolderBusy:
        raise InputError(path, "-o", "another run is writing into this folder") from None
    except OSError as error:
        raise InputError(path, "-o", error.strerror or str(error)) from None


def constraint_report(spec, placement, residuals, limit):
    out = []
    worst = placement.residuals(residuals).tolist()
    for constraint, residual in zip(spec.constraints, worst, strict=True):
        entry = {"type": constraint.type}
        for key in ("a", "b", "point", "surface", "part", "target"):
            if key in constraint.keys and not isinstance(constraint.keys[key], list):
                entry[key] = constraint.keys[key]
        entry.update(residual=residual, satisfied=bool(residual <= limit))
        if constraint.hard:
            entry["hard"] = True
        if constraint.snapped:
            entry["snapped"] = True
        out.append(entry)
    return out


def residual_limit(tolerance):
    """The residual under which a constraint counts as satisfied, for an energy tolerance."""
    return max(np.sqrt(tolerance), 1e-9)


def parameter_report(rounding, rows):
    """The report's ``parameters``: each free parameter solved (continuous and as cut, the
    bound it is held at), the misfit that rounding leaves and the parameter to free,
    the cut list and the bill of materials."""
    first, last = rounding.continuous.state, rounding.result.state
    problem = rounding.original
    at_first = dict(problem.active_bounds(first))
    at_last = dict(rounding.problem.active_bounds(last))
    solved = []
    for k in np.flatnonzero(problem.parameter_free):
        parameter = problem.parameters[k]
        bound = at_last.get(int(k)) or at_first.get(int(k))
        solved.append(
            {
                "parameter": problem.parameter_name(k),
                "unit": parameter.unit,
                "solved": round(parameter.shown(first.parameters[k]), 9),
                "cut": round(parameter.shown(last.parameters[k]), 9),
                "rounded": int(k) in rounding.rounded,
                "bound": bound,
                "bound_value": None
                if bound is None
                else parameter.shown(parameter.lower if bound == "min" else parameter.upper),
            }
        )
    return {
        "solved": solved,
        "misfit": rounding.misfit,
        "free_to_close": rounding.free_to_close,
        "closes": rounding.closes,
        "cutlist": rows,
        "bom": bill_of_materials(rows),
    }


def parameter_status(report, tolerance):
    """``at_bound`` where the continuous solve leaves constraints unsatisfied with a
    parameter at a bound, ``rounding_misfit`` where rounding leaves more than the limit;
    otherwise the report's status."""
    parameters = report["parameters"]
    unsatisfied = not all(c["satisfied"] for c in report["constraints"])
    if not unsatisfied:
        return report["status"]
    if parameters["misfit"] is not None and parameters["misfit"] > residual_limit(tolerance):
        return "rounding_misfit"
    if any(entry["bound"] for entry in parameters["solved"]):
        return "at_bound"
    return report["status"]


def report_of(spec, problem, placement, result, tolerance):
    limit = residual_limit(tolerance)
    constraints = constraint_report(spec, placement, result.residuals, limit)
    status = result.status
    if status == "converged" and not all(c["satisfied"] for c in constraints):
        status = "not_converged"
    left = freedoms(spec, problem, placement, result.state, tolerance)
    report = {
        "command": "run",
        "name": spec.name,
        "status": status,
        "method": result.method,
        "iterations": result.iterations,
        "evaluations": result.evaluations,
        "energy": result.energy,
        "initial_energy": result.initial_energy,
        "seconds": result.seconds,
        "message": result.message,
        "constraints": constraints,
        "snapped": [{"a": c.keys["a"], "b": c.keys["b"]} for c in spec.constraints if c.snapped],
        "fixed": [name for name, fixed in zip(problem.names, problem.fixed, strict=True) if fixed],
    }
    report.update(left)
    report["unconnected"] = unconnected(problem)
    if spec.solver.get("snap", 0.0) > 0:
        report["unmatched_ports"] = unmatched_ports(spec)
    if report["unconnected"] and status == "converged":
        report["status"] = "unconnected"
    elif status == "converged" and (any((left["dof"] or {}).values()) or left["parameter_dof"]):
        report["status"] = "underconstrained"
    return report


def freedoms(spec, problem, placement, state, tolerance):
    """The report's ``dof`` (per part), ``dof_description`` and ``redundant`` at a state."""
    try:
        diagnosis = diagnose(problem, state, tolerance)
    except NotFactored as error:
        return {
            "dof": None,
            "dof_total": None,
            "dof_description": [str(error)],
            "free_rolls": [],
            "free_parameters": [],
            "parameter_dof": 0,
            "redundant": [],
            "redundancy_complete": False,
        }
    counts = diagnosis.freedoms.counts
    names = dict.fromkeys(_label(spec, placement, f) for f in diagnosis.redundant)
    moving = [diagnosis.freedoms.part(k) for k in np.flatnonzero(counts)]
    return {
        "dof": dict(zip(diagnosis.freedoms.names, counts.tolist(), strict=True)),
        "dof_total": diagnosis.dof,
        "dof_description": [freedom.describe() for freedom in moving],
        "free_rolls": free_rolls(spec, problem, state, moving),
        "free_parameters": diagnosis.parameters,
        "parameter_dof": diagnosis.parameter_dof,
        "redundant": list(names),
        "redundancy_complete": diagnosis.redundancy_complete,
    }


def free_rolls(spec, problem, state, moving):
    """``"a-b"`` of each mate without ``twist`` that a part is left free to turn about:
    a rotation freedom along the mate's axis, through its origin (world frame)."""
    poses = problem.poses(state)
    rotations = {f.part: f.rotations for f in moving if f.rotations}
    out = []
    for constraint in spec.constraints:
        if constraint.type != "mate" or constraint.keys.get("twist") is not None:
            continue
        part_name, port_name = constraint.keys["a"].split(".", 1)
        other = constraint.keys["b"].split(".", 1)[0]
        turns = rotations.get(part_name, []) + rotations.get(other, [])
        if not turns:
            continue
        part = spec.parts[spec.index[part_name]]
        pose = poses[part_name]
        port = part.ports[port_name]
        axis, origin = pose[:3, :3] @ port.axis, pose[:3, :3] @ port.origin + pose[:3, 3]
        for turn in turns:
            offset = origin - turn.point
            off_axis = np.linalg.norm(offset - (offset @ turn.axis) * turn.axis)
            if abs(axis @ turn.axis) > 0.999 and off_axis <= 1e-3 * part.size:
                out.append(f"{constraint.keys['a']}-{constraint.keys['b']}")
                break
    return out


def _label(spec, placement, finding):
    """``constraints[i] type`` of the constraint a diagnostic finding is about."""
    constraint = spec.constraints[placement.constraint_of[finding.binding][finding.instance]]
    return f"{constraint.where} {constraint.type}"


def summary(report):
    worst = max(report["constraints"], key=lambda c: c["residual"], default=None)
    lines = [
        f"{report['name']}: {report['status']} ({report['method']}), energy "
        f"{report['initial_energy']:.3e} -> {report['energy']:.3e}, "
        f"{report['iterations']} iterations, {report['seconds']:.3f} s"
        + (f"; {report['message']}" if "time limit" in report.get("message", "") else ""),
    ]
    if worst is not None:
        sides = " ".join(
            str(worst[k]) for k in ("a", "b", "point", "surface", "part", "target") if k in worst
        )
        lines.append(f"worst constraint: {worst['type']} {sides}: residual {worst['residual']:.2e}")
    total = report["dof_total"] or 0
    if total:
        rolls = report["free_rolls"]
        lines.append(
            f"{total} degree{'s' * (total != 1)} of freedom left"
            + (
                f", {len(rolls)} free roll{'s' * (len(rolls) != 1)} (mates without twist): "
                f"{', '.join(rolls[:LISTED])}" + (" ..." if len(rolls) > LISTED else "")
                if rolls
                else ""
            )
        )
        described = report["dof_description"]
        lines += [f"  {line}" for line in described[:LISTED]]
        if len(described) > LISTED:
            lines.append(f"  and {len(described) - LISTED} more parts (report.json lists them)")
        if report["free_parameters"]:
            lines.append(
                f"  parameters the constraints leave free: {', '.join(report['free_parameters'])}"
            )
        lines += _sliding_line(total - sum(report["dof"].values()) - report["parameter_dof"])
    if "unmatched_ports" in report:
        unmatched = report["unmatched_ports"]
        lines.append(
            f"snapped {len(report['snapped'])} mate{'s' * (len(report['snapped']) != 1)}"
            + (": " if report["snapped"] else "")
            + ", ".join(f"{m['a']}-{m['b']}" for m in report["snapped"][:LISTED])
            + (" ..." if len(report["snapped"]) > LISTED else "")
        )
        if unmatched:
            lines.append(
                f"{len(unmatched)} port{'s' * (len(unmatched) != 1)} unmatched: "
                + ", ".join(unmatched[:LISTED])
                + (" ..." if len(unmatched) > LISTED else "")
            )
    if report["unconnected"]:
        lines.append("connected to nothing: " + ", ".join(report["unconnected"]))
    if "parameters" in report:
        lines += parameter_lines(report["parameters"])
    return "\n".join(lines)


def parameter_lines(parameters):
    """The summary's lines on solved parameters: bounds held, misfit, and the cut list."""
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


def captions(report):
    """Pictures' labels: every part's name, and for the parts of a kind their cut."""
    out = {}
    for row in report.get("parameters", {}).get("cutlist", []):
        if row["kind"] == "pipe":
            fit = ", field fit" if row["field_fit"] else ""
            out[row["part"]] = f"{row['part']}: {row['cut_length']:.1f} mm{fit}"
        else:
            out[row["part"]] = f"{row['part']}: {row['angle']:.2f} deg"
    return out or True


def checked_seconds(path, seconds):
    """``seconds`` as a float; ``InputError`` on ``path`` unless positive and finite."""
    if seconds is None:
        return None
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_MAGNITUDE):
        raise InputError(path, "--max-seconds", f"expected a positive number, got {seconds}")
    return float(seconds)


def solver_options(spec, path, max_seconds=None):
    """The options of ``solve_rounded`` that a spec's ``[solver]`` gives: ``tolerance``,
    and ``max_iterations`` and ``max_seconds`` where set (``max_seconds``, from
    ``--max-seconds``, over the spec's)."""
    options = {"tolerance": float(spec.solver.get("tolerance", 1e-10))}
    if "max_iterations" in spec.solver:
        options["max_iterations"] = int(spec.solver["max_iterations"])
    seconds = max_seconds if max_seconds is not None else spec.solver.get("max_seconds")
    if seconds is not None:
        options["max_seconds"] = checked_seconds(path, seconds)
    return options


def command_run(args, render_default=False, animate_default=False, labels_default=False):
    stages = Stages()
    spec, problem, placement, method = prepare(args.spec, args.method, args.snap, stages)
    options = solver_options(spec, args.spec, args.max_seconds)
    tolerance = options["tolerance"]
    options["callback"] = _progress(sys.stderr)
    with stages(f"solved ({method})"):
        rounding = solve_rounded(problem, method, residual_limit(tolerance), **options)
    result, problem = rounding.result, rounding.problem
    with stages("counted the freedoms"):
        report = report_of(spec, problem, placement, result, tolerance)
    parts = spec.parts
    if problem.parameters:
        parts = solved_parts(problem, result.state, rounding.continuous.state)
    rows = cutlist(parts)
    if rows:
        report["parameters"] = parameter_report(rounding, rows)
        report["status"] = parameter_status(report, tolerance)
    out = output_folder(args.output)
    with stages(f"wrote {out}/"):
        write_outputs(out, problem.names, problem.world_from_part(result.state), report, parts)
        if rows:
            write_atomic(out / "cutlist.csv", csv_text(rows, CUTLIST_COLUMNS))
            write_atomic(out / "bom.csv", csv_text(report["parameters"]["bom"], BOM_COLUMNS))
            write_atomic(out / "pipeline.pcf", pcf_text(spec.name, parts, result.poses))
    if args.render or render_default:
        from assembly.viz import pictures as viz

        rendering(out / "assembly.png")
        viz.render(
            parts,
            result.poses,
            out / "assembly.png",
            title=spec.name,
            view=args.view,
            labels=captions(report) if args.labels or labels_default else False,
        )
    if args.animate or animate_default:
        from assembly.viz import pictures as viz

        path = [problem.poses(record.state) for record in result.history]
        viz.animate(
            parts,
            path,
            out / "assembly.gif",
            title=spec.name,
            view=args.view,
            progress=frames_progress(out / "assembly.gif"),
        )
    if args.json:
        print(report_json(report), end="")
    else:
        print(summary(report))
        print(f"wrote {out}/")
    return 0 if report["status"] in ("converged", "underconstrained") else 1


def _sliding_line(count):
    """The line for freedoms of no part's pose: the sliding surface parameters."""
    if count <= 0:
        return []
    return [f"  {count} of sliding surface parameters (a contact point moves on its surface)"]


def command_check(args):
    stages = Stages()
    spec, problem, placement, method = prepare(args.spec, args.method, args.snap, stages)
    head = (
        f"{spec.path}: {len(spec.parts)} parts, {len(spec.constraints)} constraints, "
        f"{problem.size} unknowns, method {method}"
    )
    try:
        with stages("counted the freedoms"):
            diagnosis = diagnose(problem, problem.initial_state())
    except NotFactored as error:
        print("\n".join([head, *feature_lines(spec), f"freedoms not counted: {error}"]))
        return 0
    counts = diagnosis.freedoms.counts
    lines = [head, *feature_lines(spec)]
    lines.append(f"{diagnosis.dof} degree{'s' * (diagnosis.dof != 1)} of freedom left")
    lines += [f"  {diagnosis.freedoms.part(k).describe()}" for k in np.flatnonzero(counts)]
    if diagnosis.parameters:
        lines.append(f"  parameters the constraints leave free: {', '.join(diagnosis.parameters)}")
    lines += _sliding_line(diagnosis.dof - int(counts.sum()) - diagnosis.parameter_dof)
    named = dict.fromkeys(_label(spec, placement, f) for f in diagnosis.redundant)
    lines += [f"  redundant: {label}" for label in named]
    if not diagnosis.redundancy_complete:
        lines.append(
            "  redundant: not all searched at this start, where constraints are not yet "
            "satisfied; `assemble run` reports them at the solution"
        )
    print("\n".join(lines))
    return 0


def feature_lines(spec):
    """A line per group of parts with the same features: their ports, points, surfaces."""
    groups = {}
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


def command_view(args):
    """Show an output folder of ``run``, ``fit`` or ``spacetime``, by its report's command."""
    folder = Path(args.folder)
    report_file = folder / "report.json"
    if not report_file.is_file():
        raise InputError(
            folder, "report.json", "not found; run `assemble run`, `fit` or `spacetime`"
        )
    try:
        report = json.loads(report_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(report_file, "report.json", f"not JSON: {error}") from None
    command = report.get("command", "run") if isinstance(report, dict) else None
    show = {"run": _view_run, "fit": _view_fit, "spacetime": _view_spacetime}.get(command)
    if show is None:
        raise InputError(
            report_file, "command", f"{command!r} is not an output of run, fit or spacetime"
        )
    shown = show(folder, report, args)
    if shown:
        print(f"no display: wrote {shown}")
    return 0


def _needed(folder, name):
    if not (folder / name).is_file():
        raise InputError(folder, name, "not found; the folder holds no complete run")
    return folder / name


def _poses_file(folder):
    """``{part: (4, 4)}`` of a folder's ``poses.json``; a InputError where it is not JSON
    or a pose is not a rigid transform of finite numbers."""
    from assembly.core.poses import check_rigid

    path = _needed(folder, "poses.json")
    try:
        found = json.loads(path.read_text())
        poses = {str(name): np.asarray(pose, dtype=float) for name, pose in found.items()}
    except (ValueError, TypeError, AttributeError, UnicodeDecodeError) as error:
        raise InputError(path, "poses", f"not a table of 4x4 poses: {error}") from None
    for name, pose in poses.items():
        try:
            if pose.shape != (4, 4) or not np.isfinite(pose).all():
                raise ValueError("not a 4x4 matrix of finite numbers")
            check_rigid(pose)
        except ValueError as error:
            raise InputError(path, name, str(error)) from None
    return poses


def _view_run(folder, report, args):
    import trimesh

    from assembly.core.part import Part
    from assembly.viz import pictures as viz

    poses = _poses_file(folder)
    try:
        scene = trimesh.load(_needed(folder, "assembly.glb"), force="scene")
    except Exception as error:  # trimesh raises many kinds on a damaged file
        raise InputError(folder / "assembly.glb", "scene", f"cannot read: {error}") from None
    parts = [
        Part(name, scene.geometry[scene.graph[name][1]])
        for name in poses
        if name in scene.graph.nodes
    ]
    pose_of = {p.name: np.asarray(poses[p.name]) for p in parts}
    labels = captions(report) if args.labels else False
    return viz.view(parts, pose_of, folder / "view.png", view=args.view, labels=labels)


def _view_fit(folder, report, args):
    from assembly.viz import pictures as viz

    poses = _poses_file(folder)
    files = report.get("files", {})
    moving, fixed, implicit = fit_surfaces(
        *(files.get(k, report.get(k, "")) for k in ("part", "target"))
    )
    after = np.asarray(next(iter(poses.values())))
    return viz.view_fit(moving, fixed, after, implicit, folder / "view.png", view=args.view)


def _view_spacetime(folder, report, args):
    from assembly.dynamics.particle_spec import load_spacetime
    from assembly.viz import pictures as viz

    if not isinstance(report.get("spec"), str):
        raise InputError(folder / "report.json", "spec", "names no spacetime spec")
    problem = load_spacetime(report["spec"])
    try:
        table = np.loadtxt(_needed(folder, "trajectory.csv"), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise InputError(folder / "trajectory.csv", "rows", f"not a trajectory: {error}") from None
    if table.shape[1] != 7 or len(table) != problem.samples:
        raise InputError(folder / "trajectory.csv", "rows", "not the trajectory of its spec")
    return viz.view_trajectory(problem, table[:, 1:4], table[:, 4:7], folder / "view.png")


def _surface_file(path):
    """A mesh, or the ``Cloud`` of a point-cloud file; a InputError where it is neither."""
    from assembly.fitting.scans import load_surface

    problem = file_problem(path)
    if problem:
        raise InputError(path, "mesh", problem)
    try:
        return load_surface(path)
    except Exception as error:  # trimesh and numpy raise many kinds on a corrupt file
        raise InputError(path, "mesh", f"cannot read: {error}") from None


def fit_surfaces(part_path, target_path):
    """``(part, target, the target's implicit)`` of two files: meshes, or the ``(n, 3)``
    points of a point cloud; a InputError naming the file where one cannot serve."""
    from assembly.fitting.scans import Cloud
    from energies.implicit import MeshImplicit, PointsImplicit

    part, target = _surface_file(part_path), _surface_file(target_path)
    try:
        if isinstance(target, Cloud):
            implicit = PointsImplicit(target.points, target.normals)
        else:
            implicit = MeshImplicit(target)
    except ValueError as error:
        raise InputError(target_path, "mesh", str(error)) from None
    moving = part.points if isinstance(part, Cloud) else part
    fixed = target.points if isinstance(target, Cloud) else target
    return moving, fixed, implicit


def _check_samples(path, samples, points):
    """``InputError`` unless ``--samples`` lies in ``MIN_SAMPLES..MAX_SAMPLES`` and a
    scan given as ``points (n, 3)`` has at least ``MIN_SAMPLES`` of them."""
    if not MIN_SAMPLES <= samples <= MAX_SAMPLES:
        raise InputError(
            path, "--samples", f"expected {MIN_SAMPLES} to {MAX_SAMPLES:,}, got {samples}"
        )
    if isinstance(points, np.ndarray) and len(points) < MIN_SAMPLES:
        raise InputError(
            path, "points", f"{len(points)} points; a fit needs at least {MIN_SAMPLES}"
        )


def command_fit(args):
    from assembly.fitting.fit import MIN_INLIERS, fit

    moving, fixed, implicit = fit_surfaces(args.part, args.target)
    try:
        get_solver(args.method)
    except ValueError as error:
        raise InputError(args.part, "--method", str(error)) from None
    _check_samples(args.part, args.samples, moving)
    if args.inlier_distance is not None and not 0 < args.inlier_distance < np.inf:
        raise InputError(
            args.part,
            "--inlier-distance",
            f"expected a positive length, got {args.inlier_distance}",
        )
    if args.min_inliers is not None and not 0 <= args.min_inliers <= 1:
        raise InputError(
            args.part, "--min-inliers", f"expected a share from 0 to 1, got {args.min_inliers}"
        )
    if not 0 <= args.trim < 0.5:
        raise InputError(
            args.part, "--trim", f"expected a fraction below one half, got {args.trim}"
        )
    min_inliers = MIN_INLIERS if args.min_inliers is None else args.min_inliers
    loss = None if args.loss == "none" else args.loss
    try:
        result = fit(
            moving,
            fixed,
            samples=args.samples,
            method=args.method,
            loss=loss,
            trim=args.trim,
            implicit=implicit,
            inlier_distance=args.inlier_distance,
            min_inliers=min_inliers,
            max_seconds=checked_seconds(args.part, args.max_seconds),
        )
    except ValueError as error:
        raise InputError(args.part, "fit", str(error)) from None
    stem = Path(args.part).stem
    report = {
        "command": "fit",
        "status": result.status,
        "part": str(args.part),
        "target": str(args.target),
        "files": {
            "part": str(Path(args.part).resolve()),
            "target": str(Path(args.target).resolve()),
        },
        "method": args.method,
        "loss": args.loss,
        "samples": result.samples,
        "rms": result.rms,
        "trimmed_rms": result.trimmed_rms,
        "inliers": result.inliers,
        "inlier_distance": result.inlier_distance,
        "min_inliers": min_inliers,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "candidates": result.candidates,
        "ambiguous": result.ambiguous,
        "alternatives": [
            {"world_from_part": pose.tolist(), "rms": rms} for pose, rms in result.alternatives
        ],
    }
    if result.time_limited:
        limit = time_limit(args.method, args.max_seconds)
        report["message"] = f"stopped at the time limit of {limit:g} s"
    out = output_folder(args.output)
    write_atomic(out / "poses.json", poses_json([stem], [result.world_from_part]))
    write_atomic(out / "report.json", report_json(report))
    if args.render or args.animate:
        from assembly.viz import pictures as viz

        if args.render:
            rendering(out / "fit.png")
            viz.render_fit(
                moving,
                fixed,
                np.eye(4),
                result.world_from_part,
                implicit,
                out / "fit.png",
                view=args.view,
            )
        if args.animate:
            viz.animate_fit(
                moving,
                fixed,
                [np.eye(4), *result.path],
                out / "fit.gif",
                title=f"fit {stem}",
                progress=frames_progress(out / "fit.gif"),
            )
    if args.json:
        print(report_json(report), end="")
    else:
        note = (
            f", {len(result.alternatives)} equally good poses (symmetric part)"
            if result.ambiguous
            else ""
        )
        print(
            f"fit {stem} onto {Path(args.target).stem}: {result.status}, rms {result.rms:.3e} "
            f"(nearest 80%: {result.trimmed_rms:.3e}), {100 * result.inliers:.1f}% of "
            f"{result.samples} samples within {result.inlier_distance:.3g}, "
            f"{result.iterations} iterations, {result.seconds:.2f} s{note}"
            + (f"; {report['message']}" if "message" in report else "")
        )
        print(f"wrote {out}/")
    return 0 if result.status == "converged" else 1


def spacetime_status(problem, trajectory):
    """``time_limit`` where the search stopped at ``--max-seconds``, else ``infeasible``
    where a constraint or the dynamics are violated (beyond 1e-8, and 1e-6 of the
    weight), else ``converged`` where the SQP stopped by its step rule, else
    ``max_iterations``."""
    g = float(np.linalg.norm(problem.gravity)) or 1.0
    feasible = trajectory.constraint_violation <= 1e-8 and (
        trajectory.dynamics_violation <= 1e-6 * problem.mass * g
    )
    if trajectory.time_limited:
        return "time_limit"
    if not feasible:
        return "infeasible"
    return "converged" if trajectory.converged else "max_iterations"


def command_spacetime(args):
    import io

    from assembly.dynamics.particle import solve, solve_best
    from assembly.dynamics.particle_spec import load_spacetime

    problem = load_spacetime(args.spec)
    if not 0 < args.max_iterations <= MAX_ITERATIONS:
        raise InputError(
            args.spec,
            "--max-iterations",
            f"expected 1 to {MAX_ITERATIONS}, got {args.max_iterations}",
        )
    seconds = checked_seconds(args.spec, args.max_seconds)
    if problem.spheres or problem.meshes:
        trajectory = solve_best(problem, max_iterations=args.max_iterations, max_seconds=seconds)
    else:
        deadline = None if seconds is None else time.perf_counter() + seconds
        trajectory = solve(problem, max_iterations=args.max_iterations, deadline=deadline)
    status = spacetime_status(problem, trajectory)
    report = {
        "command": "spacetime",
        "spec": str(Path(args.spec).resolve()),
        "status": status,
        "samples": problem.samples,
        "objective": trajectory.objective,
        "dynamics_violation": trajectory.dynamics_violation,
        "constraint_violation": trajectory.constraint_violation,
        "iterations": trajectory.iterations,
        "seconds": trajectory.seconds,
    }
    if trajectory.time_limited:
        report["message"] = f"stopped at the time limit of {seconds:g} s"
    table = io.StringIO()
    np.savetxt(
        table,
        np.hstack([trajectory.t[:, None], trajectory.x, trajectory.f]),
        delimiter=",",
        header="t,x,y,z,fx,fy,fz",
        comments="",
        fmt="%.17g",
    )
    out = output_folder(args.output)
    write_atomic(out / "trajectory.csv", table.getvalue())
    write_atomic(out / "report.json", report_json(report))
    if args.render or args.animate:
        from assembly.viz import pictures as viz

        if args.render:
            rendering(f"{out / 'trajectory.png'} and {out / 'forces.png'}")
            viz.render_trajectory(problem, trajectory, out / "trajectory.png", out / "forces.png")
        if args.animate:
            viz.animate_trajectory(
                problem,
                trajectory,
                out / "trajectory.gif",
                progress=frames_progress(out / "trajectory.gif"),
            )
    if args.json:
        print(report_json(report), end="")
    else:
        print(
            f"spacetime: {status}, objective {trajectory.objective:.6f}, "
            f"{problem.samples} samples, {trajectory.iterations} iterations, "
            f"{trajectory.seconds:.3f} s; dynamics violation {trajectory.dynamics_violation:.1e}, "
            f"constraint violation {trajectory.constraint_violation:.1e}"
            + (f"; {report['message']}" if "message" in report else "")
        )
        print(f"wrote {out}/")
    return 0 if status == "converged" else 1


def command_motion(args):
    """Solve a spec, then fly its free parts into their places (``assembly.dynamics.motion``)."""
    from assembly.dynamics.motion.files import motion_csv, motion_glb, motion_report
    from assembly.dynamics.motion.plan import plan
    from assembly.viz import pictures as viz

    if not args.explode > 0:
        raise InputError(args.spec, "--explode", f"expected a positive number, got {args.explode}")
    if args.floor is not None and not np.isfinite(args.floor):
        raise InputError(args.spec, "--floor", f"expected a finite height, got {args.floor}")
    stages = Stages()
    began = time.perf_counter()
    if args.spec.is_dir():
        name, parts, poses, fixed, layout = _solved_folder(args.spec, args.from_layout)
    else:
        name, parts, poses, fixed, layout = _solved_spec(args, stages)
    seconds = checked_seconds(args.spec, args.max_seconds)
    with stages("planned the motion"):
        motion = plan(
            parts,
            poses,
            fixed,
            explode=args.explode,
            layout=layout,
            floor=args.floor,
            deadline=None if seconds is None else began + seconds,
        )
    report = motion_report(motion, time.perf_counter() - began)
    report["name"] = name
    cut = report["status"] != "converged" and seconds is not None
    if cut and time.perf_counter() >= began + seconds:  # a flight's path stopped short
        report["message"] = f"stopped at the time limit of {seconds:g} s"
    out = output_folder(args.output)
    write_atomic(out / "report.json", report_json(report))
    write_atomic(out / "motion.csv", motion_csv(motion))
    write_atomic(out / "motion.glb", motion_glb(parts, poses, motion))
    if not args.no_render and motion.flights:
        frames = min(6 * len(motion.flights) + 12, 240)
        viz.animate(
            parts,
            motion_path(parts, poses, motion),
            out / "motion.gif",
            frames=frames,
            title=name,
            progress=frames_progress(out / "motion.gif"),
        )
    print(motion_summary(report))
    print(f"wrote {out}/")
    return 0 if report["status"] == "converged" else 1


def command_identify(args):
    """Fit a scan against a library (``assembly.fitting.identify``); exit 1 unless identified."""
    from assembly.fitting.identify import identify, library_of
    from assembly.fitting.scans import Cloud

    if not args.k > 0:
        raise InputError(args.scan, "-k", f"expected a positive number, got {args.k}")
    scan = _surface_file(args.scan)
    _check_samples(args.scan, args.samples, scan.points if isinstance(scan, Cloud) else None)
    library = library_of(args.library)
    report = identify(
        scan.points if isinstance(scan, Cloud) else scan, library, args.k, args.samples
    )
    report.update(scan=str(args.scan), library_path=str(args.library))
    out = output_folder(args.output)
    write_atomic(out / "report.json", report_json(report))
    best = report["candidates"][0] if report["candidates"] else None
    print(
        f"identify {args.scan}: {report['status']}"
        + (
            f", {best['part']} ({best['inliers']:.1%} inliers, rms {best['rms']:.3g})"
            if best
            else ""
        )
        + f"; {report['screened']} of {report['library']} parts screened, {report['fitted']} "
        + f"fitted, {report['seconds']:.1f} s"
    )
    for entry in report["candidates"][1:]:
        print(f"  then {entry['part']}: {entry['inliers']:.1%} inliers, rms {entry['rms']:.3g}")
    print(f"wrote {out}/")
    return 0 if report["status"] == "identified" else 1


def command_batch(args):
    """Run a manifest's jobs (``assembly.pipeline.batch``); exit 1 where any job failed."""
    from assembly.pipeline.batch import read_manifest, recorded_records, run_batch

    if args.workers is not None and not args.workers > 0:
        raise InputError(
            args.manifest, "--workers", f"expected a positive number, got {args.workers}"
        )
    jobs = read_manifest(args.manifest)
    records = run_batch(args.manifest, args.output, args.scheduler, args.workers)
    everything = recorded_records(Path(args.output) / "results.jsonl")
    failed = [r for r in everything if r["exit"] != 0]
    print(
        f"batch {args.manifest}: {len(records)} jobs run, {len(jobs) - len(records)} done "
        f"before, {len(failed)} of {len(everything)} failed"
        + (": " + ", ".join(r["job"] for r in failed[:LISTED]) if failed else "")
    )
    print(f"wrote {args.output}/results.jsonl")
    return 1 if failed else 0


def _solved_spec(args, stages):
    """``(name, parts, poses, fixed, layout)`` of a spec solved as ``run`` solves it."""
    spec, problem, _, method = prepare(args.spec, None, None, stages)
    options = solver_options(spec, args.spec, args.max_seconds)
    with stages(f"solved ({method})"):
        rounding = solve_rounded(problem, method, residual_limit(options["tolerance"]), **options)
    problem, state = rounding.problem, rounding.result.state
    parts = spec.parts
    if problem.parameters:
        parts = solved_parts(problem, state, rounding.continuous.state)
    layout = None
    if args.from_layout:
        layout = dict(zip(problem.names, spec.world_from_part, strict=True))
    return spec.name, parts, problem.poses(state), problem.fixed, layout


def _solved_folder(folder, from_layout):
    """``(name, parts, poses, fixed, None)`` of the output folder of a run: its scene,
    poses and the fixed parts its report names."""
    import trimesh

    from assembly.core.part import Part

    if from_layout:
        raise InputError(folder, "--from-layout", "a run's folder holds no layout; give the spec")
    report = json.loads(_needed(folder, "report.json").read_text())
    if report.get("command") != "run" or "fixed" not in report:
        raise InputError(folder, "report.json", "not the report of a run")
    poses = json.loads(_needed(folder, "poses.json").read_text())
    scene = trimesh.load(_needed(folder, "assembly.glb"), force="scene")
    parts = [Part(name, scene.geometry[scene.graph[name][1]]) for name in poses]
    fixed = np.array([part.name in report["fixed"] for part in parts])
    poses = {name: np.asarray(pose, dtype=float) for name, pose in poses.items()}
    return report["name"], parts, poses, fixed, None


def motion_path(parts, poses, motion):
    """The whole motion as a list of ``{name: pose}``, one entry per sample of each flight."""
    current = {part.name: np.asarray(poses[part.name]) for part in parts}
    for flight in motion.flights:
        current[flight.part] = flight.start
    out = []
    for flight in motion.flights:
        path = flight.solved.path
        for rotation, translation in zip(path.rotations, path.translations, strict=True):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rotation, translation
            current[flight.part] = pose
            out.append(dict(current))
    return out


def motion_summary(report):
    parts = report["parts"]
    lines = [
        f"{report['name']}: motion {report['status']}, {len(parts)} parts flown in "
        f"{report['seconds']:.1f} s" + (f"; {report['message']}" if "message" in report else ""),
    ]
    if parts:
        least = min(parts, key=lambda p: p["clearance"])
        lines.append(
            f"smallest clearance {least['clearance']:.3g} mm ({least['part']}); straight "
            f"interpolation's {min(p['straight_clearance'] for p in parts):.3g} mm"
        )
    for entry in parts[:LISTED]:
        direction = ", ".join(f"{v:.2g}" for v in entry["direction"])
        lines.append(
            f"  {entry['order'] + 1}. {entry['part']}: in along ({direction}), effort "
            f"{entry['effort']:.3g} N^2 s, clearance {entry['clearance']:.3g} mm, {entry['status']}"
        )
    if len(parts) > LISTED:
        lines.append(f"  and {len(parts) - LISTED} more (report.json lists them)")
    if report["stuck"]:
        lines.append("no way out for: " + ", ".join(report["stuck"]))
    return "\n".join(lines)


DEMOS = {"loop": "demo.toml", "closure": "closure.toml"}


def command_demo(args):
    """The shipped demos: ``loop`` (the pipe loop, rendered and animated) and ``closure``
    (a rolling offset cut to length, rendered with its cut lengths)."""
    args.spec = MESHES / DEMOS[args.demo]
    for name in ("method", "snap", "max_seconds"):
        setattr(args, name, None)
    args.json = args.render = args.animate = False
    shown = not args.no_render
    closure = args.demo == "closure"
    return command_run(
        args, render_default=shown, animate_default=shown and not closure, labels_default=closure
    )


def _pictures(command):
    """The options of every command that draws the parts."""
    command.add_argument("--view", choices=VIEWS, default="iso", help="camera direction")
    command.add_argument("--labels", action="store_true", help="name every part in pictures")


def _outputs(command, picture, animation):
    """The options every solving command shares: output folder, pictures, JSON report."""
    command.add_argument("-o", "--output", default="out")
    command.add_argument("--render", action="store_true", help=f"also write {picture}")
    command.add_argument("--animate", action="store_true", help=f"also write {animation}")
    command.add_argument("--json", action="store_true", help="print the report as JSON")


def parser():
    top = argparse.ArgumentParser(prog="assemble", description="Place rigid parts by constraints.")
    top.add_argument("--debug", action="store_true", help="show tracebacks")
    top.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = top.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="solve a spec and write poses, report and scene")
    check = sub.add_parser("check", help="validate a spec, count freedoms; solves nothing")
    for p in (run, check):
        p.add_argument("spec", type=Path)
        p.add_argument("--method", help=f"one of {', '.join(method_names())}")
        p.add_argument("--snap", type=float, help="mate nearby opposed ports within this distance")
    run.add_argument(
        "--max-seconds", type=float, help="end each solve past this time, with its best state"
    )
    _outputs(run, "assembly.png", "assembly.gif")
    _pictures(run)
    fit = sub.add_parser(
        "fit", help="fit a part (a mesh or a point cloud) onto a target (mesh or point cloud)"
    )
    fit.add_argument("part", type=Path)
    fit.add_argument("target", type=Path)
    _outputs(fit, "fit.png", "fit.gif")
    fit.add_argument("--view", choices=VIEWS, default="iso", help="camera direction")
    fit.add_argument("--method", default="newton")
    fit.add_argument("--samples", type=int, default=10_000)
    fit.add_argument(
        "--loss", choices=["truncated", "huber", "cauchy", "none"], default="truncated"
    )
    fit.add_argument("--trim", type=float, default=0.0, help="ignore this worst fraction")
    fit.add_argument(
        "--inlier-distance",
        type=float,
        help="a sample this near the target is an inlier (default 1%% of its diagonal)",
    )
    fit.add_argument(
        "--min-inliers", type=float, help="status poor_fit (exit 1) below this share (0.5)"
    )
    fit.add_argument(
        "--max-seconds", type=float, help="end the fit past this time, with its best pose"
    )
    spacetime = sub.add_parser("spacetime", help="least-force particle trajectory (spacetime)")
    spacetime.add_argument("spec", type=Path)
    _outputs(spacetime, "trajectory.png and forces.png", "trajectory.gif")
    spacetime.add_argument("--max-iterations", type=int, default=50, help="of the SQP (50)")
    spacetime.add_argument(
        "--max-seconds", type=float, help="end the search past this time, with its best path"
    )
    motion = sub.add_parser("motion", help="fly the parts of a spec into place")
    motion.add_argument("spec", type=Path, help="a spec, or the output folder of a run")
    motion.add_argument("-o", "--output", default="out")
    motion.add_argument(
        "--explode", type=float, default=2.0, help="start distance, in part sizes (2)"
    )
    motion.add_argument(
        "--from-layout", action="store_true", help="start from the spec's rough poses"
    )
    motion.add_argument("--floor", type=float, help="a height (world z) every path keeps above")
    motion.add_argument("--no-render", action="store_true", help="write no motion.gif")
    motion.add_argument(
        "--max-seconds",
        type=float,
        help="end the solve and the paths past this time, with their best states",
    )
    identify = sub.add_parser("identify", help="which library part a scan is, and where")
    identify.add_argument("scan", type=Path, help="a mesh or a point cloud")
    identify.add_argument("library", type=Path, help="a folder of meshes or a TOML manifest")
    identify.add_argument("-o", "--output", default="out")
    identify.add_argument("-k", type=int, default=3, help="candidates to report (3)")
    identify.add_argument("--samples", type=int, default=2000, help="scan points fitted (2000)")
    batch = sub.add_parser("batch", help="run the jobs of a manifest on Dask; resumable")
    batch.add_argument("manifest", type=Path)
    batch.add_argument("-o", "--output", default="out")
    batch.add_argument("--scheduler", help="the address of a running Dask scheduler")
    batch.add_argument("--workers", type=int, help="local worker processes (one per core)")
    view = sub.add_parser("view", help="show an output folder (a PNG without a display)")
    view.add_argument("folder", type=Path)
    _pictures(view)
    demo = sub.add_parser("demo", help="solve and render a shipped assembly")
    demo.add_argument(
        "demo",
        nargs="?",
        default="loop",
        choices=DEMOS,
        help="loop: the pipe loop (default); closure: a rolling offset cut to length",
    )
    demo.add_argument("-o", "--output", default="out")
    demo.add_argument("--no-render", action="store_true", help="solve and write, draw nothing")
    _pictures(demo)
    for p in (run, check, fit, spacetime, motion, identify, batch, view, demo):
        # SUPPRESS: the subcommand's flag must not overwrite the one given before it
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    return top


def version():
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("assembly-solver")
    except PackageNotFoundError:
        return "unknown (not installed)"


COMMANDS = {
    "run": command_run,
    "check": command_check,
    "fit": command_fit,
    "spacetime": command_spacetime,
    "motion": command_motion,
    "batch": command_batch,
    "identify": command_identify,
    "view": command_view,
    "demo": command_demo,
}


INPUTS = ("spec", "part", "target", "scan", "library", "manifest")


def check_output(args):
    """A InputError, before any work, where ``args.output`` cannot be an output folder:
    an empty name (``-o .`` says the current folder), a NUL byte, a name too long, or a
    folder whose writing would overwrite or clear an input (a file of ``WRITTEN``'s
    names in it, or, for ``motion OUT``, the run folder it reads)."""
    output = getattr(args, "output", None)
    if output is None:
        return
    if not str(output):
        raise InputError("-o", "-o", "an empty folder name; give -o . for the current folder")
    problem = file_problem(output)
    if problem in ("the path holds a NUL byte", "the file name is too long"):
        raise InputError(output, "-o", problem)
    try:
        out = Path(output).resolve()
        for name in INPUTS:
            given = getattr(args, name, None)
            if given is None:
                continue
            found = Path(given).resolve()
            run_folder = name == "spec" and found == out  # ``motion OUT``: its run's outputs
            if run_folder or (found.parent == out and found.name in WRITTEN):
                raise InputError(given, "-o", f"writing into {output} would overwrite this input")
    except (OSError, RuntimeError, ValueError):  # a path that cannot be resolved: its command says
        return


def main(argv=None):
    """The command's exit status: 0 done, 1 done but not converged (or not identified),
    2 bad input (one ``error:`` line), 3 an internal error (one line; ``--debug`` shows
    its traceback), 130 interrupted."""
    args = parser().parse_args(argv)
    interrupted = watch_interrupts()
    try:
        with warnings.catch_warnings():
            if not args.debug:
                warnings.simplefilter("ignore")
            if interrupted:
                raise KeyboardInterrupt
            check_output(args)
            return COMMANDS[args.command](args)
    except InputError as error:
        if args.debug:
            raise
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("interrupted", file=sys.stderr)
        return 130
    except OSError as error:  # a disk that is full or read-only while writing
        if args.debug:
            raise
        where = shown_path(error.filename) if error.filename else "output"
        print(f"error: {where}: cannot write: {error.strerror or error}", file=sys.stderr)
        return 2
    except Exception as error:  # noqa: BLE001 - one line, never a traceback, for any fault
        if args.debug:
            raise
        if interrupted:  # a library that was loading wrapped the KeyboardInterrupt
            print("interrupted", file=sys.stderr)
            return 130
        text = " ".join(str(error).split())[:200]
        print(
            f"error: internal error: {type(error).__name__}: {text} "
            "(rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 3
    finally:
        release_folders()
