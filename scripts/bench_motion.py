"""Assembly motion against the straight interpolation and against OMPL's RRT-Connect.

    python scripts/bench_motion.py [--seeds 5] [--time-limit 5] [--quick]

Cases: the peg into its bore from the exploded pose and from a tilted layout pose
(0.5 mm radial clearance), the key from under the lid (a dog leg), and the pipe-loop
demo (25 free parts, exploded). For every flight, in the same run and the same scene
(the parts already in place, as one signed distance):

- ours: ``assembly.dynamics.motion.plan`` (disassembly order, then the spacetime SQP);
- the straight interpolation from the same start (translation along the line,
  rotation by slerp, the same rest-to-rest timing);
- OMPL's RRT-Connect on SE(3) (pip ``ompl``), a state valid where the part's surface
  samples are no deeper than 0.1 mm in the parts in place, its path simplified and
  timed as the straight one, over ``--seeds`` seeds (medians).

Each row gives seconds, effort (N^2 s, ``assembly.dynamics.motion.path``) and the smallest
clearance on a grid 10 times finer than the samples, summed or least over the flights
(RRT-Connect's over the flights it planned); ``collisions`` counts flights deeper than
0.1 mm, ``failed plans`` those RRT-Connect found no path for within ``--time-limit``.
``--quick`` leaves out the demo.
Also the time of one path's solve at 31 to 481 samples (the inequality path's scaling).
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from assembly.dynamics.motion.path import PathProblem, solve_path  # noqa: E402
from assembly.dynamics.motion.plan import fine_poses, plan, smallest_clearance, union_implicit  # noqa: E402
from assembly.solvers import solve  # noqa: E402
from assembly.spec import build_problem, load_spec  # noqa: E402
from tests.cli.test_motion import key_spec, peg_spec  # noqa: E402

CONTACT = 0.1  # mm
NEWTON = 1e-3


def solved_scene(spec_path):
    spec = load_spec(spec_path)
    problem, _ = build_problem(spec)
    result = solve(problem, spec.solver.get("method", "newton"), tolerance=1e-12)
    layout = dict(zip(problem.names, spec.world_from_part, strict=True))
    return spec.parts, problem.poses(result.state), problem.fixed, layout


def rrt_connect(problem, obstacles, seed, time_limit):
    """An RRT-Connect path ``(rotations, translations)`` at the problem's samples, or None."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(seed + 1)
    ou.setLogLevel(ou.LOG_NONE)
    body = problem.body
    ends = np.array([problem.start[:3, 3], problem.end[:3, 3]])
    low = np.minimum(ends.min(axis=0), obstacles.vertices.min(axis=0)) - 2 * body.length
    high = np.maximum(ends.max(axis=0), obstacles.vertices.max(axis=0)) + 2 * body.length
    space = ob.SE3StateSpace()
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(low[k]))
        bounds.setHigh(k, float(high[k]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    def valid(state):
        q = state.rotation()
        rotation = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        points = body.samples @ rotation.T + [state.getX(), state.getY(), state.getZ()]
        return bool(obstacles.implicit(points)[0].min() >= -CONTACT)

    setup.setStateValidityChecker(valid)
    setup.getSpaceInformation().setStateValidityCheckingResolution(0.002)
    states = []
    for pose in (problem.start, problem.end):
        state = space.allocState()
        state.setXYZ(*map(float, pose[:3, 3]))
        x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
        q = state.rotation()
        q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
        states.append(state)
    setup.setStartAndGoalStates(states[0], states[1])
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    if not setup.solve(time_limit) or not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution()
    path = setup.getSolutionPath()
    path.interpolate(200)
    poses = []
    for k in range(path.getStateCount()):
        state = path.getState(k)
        q = state.rotation()
        poses.append(([q.x, q.y, q.z, q.w], [state.getX(), state.getY(), state.getZ()]))
    quaternions = np.array([p[0] for p in poses])
    translations = np.array([p[1] for p in poses])
    return timed(problem, Rotation.from_quat(quaternions), translations)


def timed(problem, rotations, translations):
    """A polyline of poses resampled at the problem's samples, rest to rest, by arc length
    (part lengths for turns) with the smooth-step profile of the straight path."""
    steps = np.linalg.norm(np.diff(translations, axis=0), axis=1)
    turns = (rotations[1:] * rotations[:-1].inv()).magnitude() * problem.body.length
    along = np.concatenate([[0.0], np.cumsum(np.hypot(steps, turns))])
    u = np.clip((np.arange(problem.n) - 1.0) / (problem.n - 3), 0.0, 1.0)
    at = (3 * u**2 - 2 * u**3) * along[-1]
    index = np.clip(np.searchsorted(along, at, side="right") - 1, 0, len(along) - 2)
    span = np.maximum(along[index + 1] - along[index], 1e-300)
    s = np.clip((at - along[index]) / span, 0.0, 1.0)
    out_t = translations[index] + s[:, None] * (translations[index + 1] - translations[index])
    relative = (rotations[index + 1] * rotations[index].inv()).as_rotvec()
    out_r = (Rotation.from_rotvec(s[:, None] * relative) * rotations[index]).as_matrix()
    return out_r, out_t


def measured(problem, obstacles, rotations, translations):
    path = problem.path(rotations, translations)
    clear = smallest_clearance(problem.body, obstacles, *fine_poses(path))
    return problem.effort(path) * NEWTON**2, clear


def case(name, parts, poses, fixed, layout, seeds, time_limit):
    """Rows for one case: ours, the straight interpolation, RRT-Connect."""
    began = time.perf_counter()
    motion = plan(parts, poses, fixed, layout=layout)
    ours_seconds = time.perf_counter() - began
    index = {part.name: part for part in parts}
    in_place = [part for part, f in zip(parts, fixed, strict=True) if f]
    totals = {"ours": [ours_seconds, 0.0, np.inf, 0], "straight": [0.0, 0.0, np.inf, 0]}
    rrt = {seed: [0.0, 0.0, np.inf, 0, 0] for seed in range(seeds)}
    for flight in motion.flights:
        body = motion.bodies[flight.part]
        obstacles = union_implicit(in_place, poses)
        count = len(flight.solved.path.translations)
        problem = PathProblem(body, flight.start, flight.end, motion.duration, count, obstacles)
        totals["ours"][1] += flight.solved.effort * NEWTON**2
        totals["ours"][2] = min(totals["ours"][2], flight.clearance)
        totals["ours"][3] += flight.clearance < -CONTACT
        start = time.perf_counter()
        straight = problem.straight()
        effort, clear = measured(problem, obstacles, straight.rotations, straight.translations)
        totals["straight"][0] += time.perf_counter() - start
        totals["straight"][1] += effort
        totals["straight"][2] = min(totals["straight"][2], clear)
        totals["straight"][3] += clear < -CONTACT
        for seed in range(seeds):
            if obstacles is None:
                found = (straight.rotations, straight.translations)
                seconds = 0.0
            else:
                start = time.perf_counter()
                found = rrt_connect(problem, obstacles, seed, time_limit)
                seconds = time.perf_counter() - start
            rrt[seed][0] += seconds
            if found is None:
                rrt[seed][4] += 1
                continue
            effort, clear = measured(problem, obstacles, *found)
            rrt[seed][1] += effort
            rrt[seed][2] = min(rrt[seed][2], clear)
            rrt[seed][3] += clear < -CONTACT
        in_place.append(index[flight.part])
    median = np.median(np.array([v for v in rrt.values()]), axis=0)
    rows = [(name, method, *values) for method, values in totals.items()]
    rows.append((name, f"rrt-connect (median of {seeds})", *median[:4], median[4]))
    return rows, len(motion.flights)


def scaling():
    """Seconds of one path's solve (the peg from its layout pose) at more and more samples."""
    with tempfile.TemporaryDirectory() as folder:
        parts, poses, fixed, layout = solved_scene(peg_spec(Path(folder)))
    from assembly.dynamics.motion.body import body_of

    body = body_of(parts[1].mesh)
    obstacles = union_implicit([parts[0]], poses)
    end = np.asarray(poses["peg"])
    start = end.copy()
    start[:3, 3] += [0.0, 0.0, 2 * body.length]
    out = []
    for n in (31, 61, 121, 241, 481):
        problem = PathProblem(body, start, end, 2.0, n, obstacles)
        began = time.perf_counter()
        solved = solve_path(problem)
        seconds = time.perf_counter() - began
        out.append((n, seconds, solved.iterations, seconds / solved.iterations))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=5.0, help="RRT-Connect, per part")
    parser.add_argument("--quick", action="store_true", help="leave out the demo")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        (folder / "peg").mkdir()
        (folder / "key").mkdir()
        peg = solved_scene(peg_spec(folder / "peg"))
        key = solved_scene(key_spec(folder / "key"))
        cases = [
            ("peg, exploded", *peg[:3], None),
            ("peg, from layout", *peg[:3], peg[3]),
            ("key under a lid", *key[:3], None),
        ]
        if not args.quick:
            cases.append(("pipe-loop demo", *solved_scene(ROOT / "meshes" / "demo.toml")[:3], None))
        for name, parts, poses, fixed, layout in cases:
            found, flights = case(name, parts, poses, fixed, layout, args.seeds, args.time_limit)
            rows += found
            print(f"{name}: {flights} flights", file=sys.stderr, flush=True)
    print("| case | method | seconds | effort (N^2 s) | smallest clearance (mm) | collisions |"
          " failed plans |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name, method, seconds, effort, clear, collisions, *failed in rows:
        shown = (f"{effort:.4g}", f"{clear:.3g}") if np.isfinite(clear) else ("-", "-")
        failed = f"{failed[0]:g}" if failed else ""
        print(
            f"| {name} | {method} | {seconds:.2f} | {shown[0]} | {shown[1]} | "
            f"{collisions:g} | {failed} |"
        )
    print("\n| samples | seconds | iterations | seconds per iteration |")
    print("|---|---|---|---|")
    for n, seconds, iterations, each in scaling():
        print(f"| {n} | {seconds:.3f} | {iterations} | {each:.4f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
