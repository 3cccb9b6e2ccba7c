"""The ``assemble`` command: run, check, view and demo (see SPEC.md).

Exit status: 0 converged, 1 solved with some constraint unsatisfied, 2 bad input
(one line ``error: <file>: <where>: <what>`` on stderr, nothing written).
"""

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from assembly.analysis import NotFactored, diagnose
from assembly.outputs import poses_json, report_json, write_atomic, write_outputs
from assembly.snap import snap_mates
from assembly.solvers import get_solver, method_names, solve
from assembly.solvers.nlopt_adapter import NloptSolver
from assembly.spec import SpecError, build_problem, load_spec

MESHES = Path(__file__).resolve().parents[1] / "meshes"


class BadInput(Exception):
    """A bad command line, reported like a bad spec."""


def _method(spec, override):
    name = override or spec.solver.get("method", "newton")
    where = "--method" if override else "solver.method"
    try:
        return name, get_solver(name), where
    except ValueError as error:
        raise SpecError(spec.path, where, str(error)) from None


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
        raise SpecError(spec.path, f"{hard[0].where}.hard", str(error)) from None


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
    """Load, snap and build; every failure is a SpecError."""
    stages = stages or Stages()
    with stages(f"read {spec_path}"):
        spec = load_spec(spec_path)
    name, solver, where = _method(spec, method)
    distance = snap if snap is not None else spec.solver.get("snap", 0.0)
    for entry, place in snap_mates(spec, distance) if distance > 0 else []:
        spec.add(entry, place, snapped=True)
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


def report_of(spec, problem, placement, result, tolerance):
    limit = max(np.sqrt(tolerance), 1e-9)
    constraints = constraint_report(spec, placement, result.residuals, limit)
    status = result.status
    if status == "converged" and not all(c["satisfied"] for c in constraints):
        status = "not_converged"
    report = {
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
    }
    report.update(freedoms(spec, problem, placement, result.state, tolerance))
    return report


def freedoms(spec, problem, placement, state, tolerance):
    """The report's ``dof`` (per part), ``dof_description`` and ``redundant`` at a state."""
    try:
        diagnosis = diagnose(problem, state, tolerance)
    except NotFactored as error:
        return {
            "dof": None,
            "dof_description": [str(error)],
            "redundant": [],
            "redundancy_complete": False,
        }
    counts = diagnosis.freedoms.counts
    names = dict.fromkeys(_label(spec, placement, f) for f in diagnosis.redundant)
    return {
        "dof": dict(zip(diagnosis.freedoms.names, counts.tolist(), strict=True)),
        "dof_description": [diagnosis.freedoms.part(k).describe() for k in np.flatnonzero(counts)],
        "redundant": list(names),
        "redundancy_complete": diagnosis.redundancy_complete,
    }


def _label(spec, placement, finding):
    """``constraints[i] type`` of the constraint a diagnostic finding is about."""
    constraint = spec.constraints[placement.constraint_of[finding.binding][finding.instance]]
    return f"{constraint.where} {constraint.type}"


def summary(report):
    worst = max(report["constraints"], key=lambda c: c["residual"], default=None)
    lines = [
        f"{report['name']}: {report['status']} ({report['method']}), energy "
        f"{report['initial_energy']:.3e} -> {report['energy']:.3e}, "
        f"{report['iterations']} iterations, {report['seconds']:.3f} s",
    ]
    if worst is not None:
        sides = " ".join(
            str(worst[k]) for k in ("a", "b", "point", "surface", "part", "target") if k in worst
        )
        lines.append(f"worst constraint: {worst['type']} {sides}: residual {worst['residual']:.2e}")
    if report["snapped"]:
        lines.append(
            f"snapped {len(report['snapped'])} mates: "
            + ", ".join(f"{m['a']}-{m['b']}" for m in report["snapped"])
        )
    return "\n".join(lines)


def command_run(args, render_default=False, animate_default=False):
    stages = Stages()
    spec, problem, placement, method = prepare(args.spec, args.method, args.snap, stages)
    tolerance = float(spec.solver.get("tolerance", 1e-10))
    options = {"tolerance": tolerance, "callback": _progress(sys.stderr)}
    if "max_iterations" in spec.solver:
        options["max_iterations"] = int(spec.solver["max_iterations"])
    with stages(f"solved ({method})"):
        result = solve(problem, method, **options)
    with stages("counted the freedoms"):
        report = report_of(spec, problem, placement, result, tolerance)
    out = Path(args.output)
    with stages(f"wrote {out}/"):
        write_outputs(out, problem.names, problem.world_from_part(result.state), report, spec.parts)
    if args.render or render_default:
        from assembly import viz

        viz.render(spec.parts, result.poses, out / "assembly.png", title=spec.name)
    if args.animate or animate_default:
        from assembly import viz

        path = [problem.poses(record.state) for record in result.history]
        viz.animate(spec.parts, path, out / "assembly.gif", title=spec.name)
    if args.json:
        print(report_json(report), end="")
    else:
        print(summary(report))
        print(f"wrote {out}/")
    return 0 if report["status"] == "converged" else 1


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
        print(f"{head}\nfreedoms not counted: {error}")
        return 0
    counts = diagnosis.freedoms.counts
    lines = [head, f"{diagnosis.dof} degree{'s' * (diagnosis.dof != 1)} of freedom left"]
    lines += [f"  {diagnosis.freedoms.part(k).describe()}" for k in np.flatnonzero(counts)]
    named = dict.fromkeys(_label(spec, placement, f) for f in diagnosis.redundant)
    lines += [f"  redundant: {label}" for label in named]
    if not diagnosis.redundancy_complete:
        lines.append(
            "  redundant: not all searched at this start, where constraints are not yet "
            "satisfied; `assemble run` reports them at the solution"
        )
    print("\n".join(lines))
    return 0


def command_view(args):
    from assembly import viz
    from assembly.part import Part

    folder = Path(args.folder)
    glb, poses_file = folder / "assembly.glb", folder / "poses.json"
    for needed in (glb, poses_file):
        if not needed.is_file():
            raise SpecError(folder, needed.name, "not found; run `assemble run` first")
    import trimesh

    scene = trimesh.load(glb, force="scene")
    poses = json.loads(poses_file.read_text())
    parts = [
        Part(name, scene.geometry[scene.graph[name][1]])
        for name in poses
        if name in scene.graph.nodes
    ]
    shown = viz.view(parts, {p.name: np.asarray(poses[p.name]) for p in parts}, folder / "view.png")
    if shown:
        print(f"no display: wrote {shown}")
    return 0


def command_fit(args):
    from assembly.fit import fit
    from assembly.part import load_mesh

    meshes = []
    for path in (args.part, args.target):
        if not Path(path).is_file():
            raise SpecError(path, "mesh", "file not found")
        try:
            meshes.append(load_mesh(path))
        except Exception as error:  # trimesh raises many kinds on a corrupt file
            raise SpecError(path, "mesh", f"cannot read: {error}") from None
    try:
        get_solver(args.method)
    except ValueError as error:
        raise SpecError(args.part, "--method", str(error)) from None
    if args.samples <= 0:
        raise SpecError(args.part, "--samples", f"expected a positive number, got {args.samples}")
    part_mesh, target_mesh = meshes
    loss = None if args.loss == "none" else args.loss
    try:
        result = fit(
            part_mesh,
            target_mesh,
            samples=args.samples,
            method=args.method,
            loss=loss,
            trim=args.trim,
        )
    except ValueError as error:
        raise SpecError(args.part, "fit", str(error)) from None
    stem = Path(args.part).stem
    report = {
        "status": "converged",
        "part": str(args.part),
        "target": str(args.target),
        "method": args.method,
        "loss": args.loss,
        "samples": result.samples,
        "rms": result.rms,
        "trimmed_rms": result.trimmed_rms,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "candidates": result.candidates,
        "ambiguous": result.ambiguous,
        "alternatives": [
            {"world_from_part": pose.tolist(), "rms": rms} for pose, rms in result.alternatives
        ],
    }
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "poses.json", poses_json([stem], [result.world_from_part]))
    write_atomic(out / "report.json", report_json(report))
    if args.render or args.animate:
        from assembly import viz
        from energies.implicit import MeshImplicit

        implicit = MeshImplicit(target_mesh)
        if args.render:
            viz.render_fit(
                part_mesh, target_mesh, np.eye(4), result.world_from_part, implicit, out / "fit.png"
            )
        if args.animate:
            from assembly.part import Part

            parts = [Part("target", target_mesh, fixed=True), Part(stem, part_mesh)]
            path = [{"target": np.eye(4), stem: np.eye(4)}]
            path += [{"target": np.eye(4), stem: pose} for pose in result.path]
            viz.animate(parts, path, out / "fit.gif", title=f"fit {stem}")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        note = (
            f", {len(result.alternatives)} equally good poses (symmetric part)"
            if result.ambiguous
            else ""
        )
        print(
            f"fit {stem} onto {Path(args.target).stem}: rms {result.rms:.3e} "
            f"(nearest 80%: {result.trimmed_rms:.3e}), {result.samples} samples, "
            f"{result.iterations} iterations, {result.seconds:.2f} s{note}"
        )
        print(f"wrote {out}/")
    return 0


def command_spacetime(args):
    import io

    from assembly.spacetime import solve, solve_best
    from assembly.spacetime_spec import load_spacetime

    problem = load_spacetime(args.spec)
    trajectory = solve_best(problem) if problem.spheres or problem.meshes else solve(problem)
    g = float(np.linalg.norm(problem.gravity)) or 1.0
    satisfied = trajectory.constraint_violation <= 1e-8 and (
        trajectory.dynamics_violation <= 1e-6 * problem.mass * g
    )
    report = {
        "status": "converged" if satisfied else "not_converged",
        "samples": problem.samples,
        "objective": trajectory.objective,
        "dynamics_violation": trajectory.dynamics_violation,
        "constraint_violation": trajectory.constraint_violation,
        "iterations": trajectory.iterations,
        "seconds": trajectory.seconds,
    }
    table = io.StringIO()
    np.savetxt(
        table,
        np.hstack([trajectory.t[:, None], trajectory.x, trajectory.f]),
        delimiter=",",
        header="t,x,y,z,fx,fy,fz",
        comments="",
        fmt="%.17g",
    )
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "trajectory.csv", table.getvalue())
    write_atomic(out / "report.json", json.dumps(report, indent=2) + "\n")
    if args.render or args.animate:
        from assembly import viz

        if args.render:
            viz.render_trajectory(problem, trajectory, out / "trajectory.png", out / "forces.png")
        if args.animate:
            viz.animate_trajectory(problem, trajectory, out / "trajectory.gif")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(
            f"spacetime: {report['status']}, objective {trajectory.objective:.6f}, "
            f"{problem.samples} samples, {trajectory.iterations} iterations, "
            f"{trajectory.seconds:.3f} s; dynamics violation {trajectory.dynamics_violation:.1e}, "
            f"constraint violation {trajectory.constraint_violation:.1e}"
        )
        print(f"wrote {out}/")
    return 0 if satisfied else 1


def command_demo(args):
    args.spec = MESHES / "demo.toml"
    for name in ("method", "snap"):
        setattr(args, name, None)
    args.json = args.render = args.animate = False
    return command_run(args, render_default=True, animate_default=True)


def _outputs(command, picture, animation):
    """The options every solving command shares: output folder, pictures, JSON report."""
    command.add_argument("-o", "--output", default="out")
    command.add_argument("--render", action="store_true", help=f"also write {picture}")
    command.add_argument("--animate", action="store_true", help=f"also write {animation}")
    command.add_argument("--json", action="store_true", help="print the report as JSON")


def parser():
    top = argparse.ArgumentParser(prog="assemble", description="Place rigid parts by constraints.")
    top.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = top.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="solve a spec and write poses, report and scene")
    check = sub.add_parser("check", help="validate a spec, count freedoms; solves nothing")
    for p in (run, check):
        p.add_argument("spec", type=Path)
        p.add_argument("--method", help=f"one of {', '.join(method_names())}")
        p.add_argument("--snap", type=float, help="mate nearby opposed ports within this distance")
    _outputs(run, "assembly.png", "assembly.gif")
    fit = sub.add_parser("fit", help="fit a part mesh onto a target mesh")
    fit.add_argument("part", type=Path)
    fit.add_argument("target", type=Path)
    _outputs(fit, "fit.png", "fit.gif")
    fit.add_argument("--method", default="newton")
    fit.add_argument("--samples", type=int, default=10_000)
    fit.add_argument(
        "--loss", choices=["truncated", "huber", "cauchy", "none"], default="truncated"
    )
    fit.add_argument("--trim", type=float, default=0.0, help="ignore this worst fraction")
    spacetime = sub.add_parser("spacetime", help="least-force particle trajectory (spacetime)")
    spacetime.add_argument("spec", type=Path)
    _outputs(spacetime, "trajectory.png and forces.png", "trajectory.gif")
    view = sub.add_parser("view", help="show an output folder (a PNG without a display)")
    view.add_argument("folder", type=Path)
    demo = sub.add_parser("demo", help="solve and render the shipped pipe assembly")
    demo.add_argument("-o", "--output", default="out")
    for p in (run, check, fit, spacetime, view, demo):
        p.add_argument("--debug", action="store_true", help="show tracebacks")
    return top


COMMANDS = {
    "run": command_run,
    "check": command_check,
    "fit": command_fit,
    "spacetime": command_spacetime,
    "view": command_view,
    "demo": command_demo,
}


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except SpecError as error:
        if args.debug:
            raise
        print(f"error: {error}", file=sys.stderr)
        return 2


def entry():
    sys.exit(main())


if __name__ == "__main__":
    entry()
