"""Any nlopt algorithm by name, with exact gradients, behind the common result.

nlopt runs in the chart ``x -> retract(start, x)`` around the starting state; gradients
reach the chart through ``problem.retraction_jacobian(x)``. Hard equalities and
inequalities become nlopt's vector constraints (``c_eq = 0``, projected onto the row
space of its Jacobian at the start; ``-c_in <= 0``) where the algorithm takes them.
Bounds of free parameters are nlopt's bounds, moved into the chart.
Return codes and nlopt's exceptions map to ``Termination`` here and nowhere else.
"""

import time
from typing import Any, cast

import nlopt
import numpy as np

from assembly.solvers.base import (
    LEAVABLE,
    Counted,
    finish,
    options_with_defaults,
    past_time_limit,
    record,
    stalled,
)
from assembly.solvers.escape import escape
from assembly.solvers.protocols import ConstrainedProblem, Options, Problem, State
from assembly.solvers.result import SolveResult, Termination
from energies.tolerances import (
    LEAST_SECONDS,
    NLOPT_CONSTRAINT_SHARE,
    NLOPT_ENERGY_SHARE,
    ROW_SPACE_RANK,
)

TAKES_EQUALITY = {
    "LD_SLSQP",
    "LN_COBYLA",
    "LD_AUGLAG",
    "LD_AUGLAG_EQ",
    "LN_AUGLAG",
    "LN_AUGLAG_EQ",
    "AUGLAG",
    "AUGLAG_EQ",
    "GN_ISRES",
}
TAKES_INEQUALITY = TAKES_EQUALITY | {
    "LD_MMA",
    "LD_CCSAQ",
    "GN_ORIG_DIRECT",
    "GN_ORIG_DIRECT_L",
    "GN_AGS",
}
NEEDS_LOCAL = {
    "AUGLAG",
    "AUGLAG_EQ",
    "LD_AUGLAG",
    "LD_AUGLAG_EQ",
    "LN_AUGLAG",
    "LN_AUGLAG_EQ",
    "G_MLSL",
    "G_MLSL_LDS",
    "GN_MLSL",
    "GN_MLSL_LDS",
    "GD_MLSL",
    "GD_MLSL_LDS",
}


def algorithm_names() -> list[str]:
    """The names of nlopt's algorithms, as ``nlopt:<ALGORITHM>`` takes them."""
    return sorted(
        n
        for n in dir(nlopt)
        if n.isupper() and n.split("_")[0] in ("LD", "LN", "GN", "GD", "G", "AUGLAG")
    )


class NloptSolver:
    """``nlopt:<ALGORITHM>``, e.g. ``nlopt:LD_LBFGS`` or ``nlopt:LD_SLSQP``."""

    takes_hard = True
    options: Options = {"max_evaluations": None, "bounds": None, "segment_evaluations": 20}

    def __init__(self, algorithm: str) -> None:
        if algorithm not in algorithm_names():
            raise ValueError(f"unknown nlopt algorithm {algorithm!r}")
        self.algorithm = algorithm
        self.name = f"nlopt:{algorithm}"
        self.derivative_free = algorithm.split("_")[0] in ("LN", "GN")
        self.global_ = algorithm.split("_")[0] in ("GN", "GD", "G")

    def check_hard(self, problem: Problem) -> None:
        """Refuse hard constraints of kinds the algorithm cannot take (ValueError)."""
        if not getattr(problem, "has_hard", False):
            return
        constraints = cast(ConstrainedProblem, problem).constraints(problem.initial_state())
        if constraints.equality.size and self.algorithm not in TAKES_EQUALITY:
            raise ValueError(
                f"method {self.name!r} cannot take hard equality constraints; nlopt "
                f"algorithms that do: {', '.join(sorted(TAKES_EQUALITY))} (or use 'sqp')"
            )
        if constraints.inequality.size and self.algorithm not in TAKES_INEQUALITY:
            raise ValueError(
                f"method {self.name!r} cannot take hard inequality constraints; nlopt "
                f"algorithms that do: {', '.join(sorted(TAKES_INEQUALITY))} (or use 'sqp')"
            )

    def solve(self, problem: Problem, state: State = None, **options: Any) -> SolveResult:
        """Minimize as ``base.run`` does, with nlopt's algorithm between escapes.

        An iteration is an evaluation that improves on the best point so far: lower
        violation of the hard constraints while they are violated, lower energy once
        they hold. The run stops by the shared rules (``base.stalled``) and leaves a
        stationary point by ``escape`` as the other methods do.
        """
        options = options_with_defaults(options, self.options)
        self.check_hard(problem)
        counted = Counted(problem)
        start_time = time.perf_counter()
        state = problem.initial_state() if state is None else state
        best = counted.iterate(state)
        initial_energy = best.energy
        history = [record(counted, best)]
        rng = np.random.default_rng(0)
        escapes = 0
        seconds = options["max_seconds"]
        deadline = None if seconds is None else start_time + seconds
        budget = self._budget(problem, options)
        segment = budget
        if getattr(problem, "has_hard", False):
            sample = cast(ConstrainedProblem, problem).constraints(state, jacobian=False)
            if sample.equality.size:
                segment = options["segment_evaluations"]
        while True:
            limit = min(segment, budget)
            before = best
            best, termination, message, used = self._optimize(
                counted, best, history, options, limit, deadline
            )
            budget -= used
            if used >= limit and budget > 0 and best is not before:
                continue  # a segment ended while improving: on, in a chart at its best
            if termination not in LEAVABLE or escapes >= options["max_escapes"]:
                break
            moved = escape(counted, best.state, rng)
            if moved is None:
                break
            escapes += 1
            best = counted.iterate(moved[0])
            best.step = moved[1]
            history.append(record(counted, best))
        if escapes:
            message += f" (left {escapes} stationary start{'s' if escapes > 1 else ''})"
        return finish(
            self.name,
            counted,
            best,
            initial_energy,
            termination,
            message,
            len(history) - 1,
            start_time,
            history,
        )

    def _optimize(self, problem, start, history, options, limit, deadline=None):
        """One nlopt run from ``start`` of at most ``limit`` evaluations, ended by
        ``deadline`` (``time.perf_counter`` seconds) where one is given: ``(best
        iterate, termination, message, evaluations)``."""
        if deadline is not None and time.perf_counter() >= deadline:
            return start, *past_time_limit(options), 0
        n = problem.size
        scale = problem.variable_scale()
        cache = {np.zeros(n).tobytes(): (start, problem.retraction_jacobian(np.zeros(n)))}
        tolerance = options["constraint_tolerance"]
        best = {"iterate": start, "x": np.zeros(n)}
        stop: dict[str, tuple[Termination, str] | None] = {"reason": None}
        # the objective reaches the optimizer through this list, emptied after the run:
        # nlopt holds the objective in C++, where a cycle through it is never collected
        # (it would keep the problem and its distance trees alive past the exit)
        running = []

        def at(x):
            key = x.tobytes()
            if key not in cache:
                cache.clear()
                chart = problem.retraction_jacobian(x)
                cache[key] = (problem.iterate(problem.retract(start.state, x)), chart)
            return cache[key]

        def consider(iterate, x):
            if not _improves(iterate, best["iterate"], tolerance):
                return
            iterate.step = float(np.linalg.norm((x - best["x"]) / scale))
            best.update(iterate=iterate, x=x.copy())
            history.append(record(problem, iterate))
            if options["callback"] is not None and options["callback"](history[-1]):
                stop["reason"] = (Termination.STOPPED, "the callback asked to stop")
            elif len(history) - 1 >= options["max_iterations"]:
                done = len(history) - 1
                stop["reason"] = (Termination.MAX_ITERATIONS, f"stopped after {done} iterations")

        def objective(x, grad):
            iterate, chart = at(x)
            if grad.size:  # nlopt keeps its own bounds: the gradient unprojected
                grad[:] = chart.T @ (2.0 * (iterate.jacobian.T @ iterate.residual))
            if stop["reason"] is None:
                consider(iterate, x)
                if stop["reason"] is None and deadline is not None:
                    if time.perf_counter() >= deadline:
                        stop["reason"] = past_time_limit(options)
                if stop["reason"] is not None:
                    running[0].force_stop()
            return iterate.energy

        opt = nlopt.opt(getattr(nlopt, self.algorithm), n)
        running.append(opt)
        opt.set_min_objective(objective)
        self._configure(opt, problem, start.state, options, limit)
        if deadline is not None:
            opt.set_maxtime(max(deadline - time.perf_counter(), LEAST_SECONDS))
        if getattr(problem, "has_hard", False):
            self._add_constraints(opt, problem, at, options)
        termination, message = Termination.SMALL_STEP, ""
        try:
            x = opt.optimize(np.zeros(n))
            code = opt.last_optimize_result()
            consider(at(x)[0], x)
            message = f"nlopt: {_CODES.get(code, str(code))}"
            if code == nlopt.MAXEVAL_REACHED:
                termination = Termination.MAX_ITERATIONS
            elif code == nlopt.MAXTIME_REACHED:
                termination, message = past_time_limit(options)
        except nlopt.ForcedStop:
            message = "nlopt: forced stop"
        except nlopt.RoundoffLimited:
            message = "nlopt: roundoff limited"
        except _NLOPT_ERRORS as error:
            message = (
                f"nlopt failed ({type(error).__name__}{': ' + str(error) if str(error) else ''})"
            )
            termination = Termination.FAILED
        finally:
            running.clear()
        used = opt.get_numevals()
        if stop["reason"] is not None:
            termination, message = stop["reason"]
        if termination in (Termination.STOPPED, Termination.TIME_LIMIT):
            return best["iterate"], termination, message, used
        termination, message = stalled(problem, best["iterate"], termination, message, options)
        return best["iterate"], termination, message, used

    def _budget(self, problem, options):
        """The evaluations a solve may spend: ``max_evaluations``, or by default two per
        iteration (twenty per unknown without derivatives)."""
        limit = options["max_evaluations"]
        if limit is None:
            per_iteration = 20 * problem.size if self.derivative_free else 2
            limit = options["max_iterations"] * per_iteration
        return int(limit)

    def _configure(self, opt, problem, state, options, limit):
        opt.set_maxeval(max(int(limit), 1))
        opt.set_ftol_abs(options["tolerance"] * NLOPT_ENERGY_SHARE)
        opt.set_xtol_abs(options["step_tolerance"])
        if not getattr(problem, "has_hard", False):
            opt.set_stopval(options["tolerance"])
        scale = problem.variable_scale()
        if self.derivative_free:
            opt.set_initial_step(0.05 * scale)
        lower, upper = np.full(problem.size, -np.inf), np.full(problem.size, np.inf)
        if self.global_ or options["bounds"] is not None:
            reach = options["bounds"] if options["bounds"] is not None else 1.0
            lower, upper = -reach * scale * np.pi, reach * scale * np.pi
        if hasattr(problem, "parameter_free") and problem.parameter_free.any():
            free = problem.parameter_free
            q = state.parameters[free]
            lower[problem.parameter_offset :] = problem.lower[free] - q
            upper[problem.parameter_offset :] = problem.upper[free] - q
        if np.isfinite(lower).any() or np.isfinite(upper).any():
            opt.set_lower_bounds(lower)
            opt.set_upper_bounds(upper)
        if self.algorithm in NEEDS_LOCAL:
            local_algorithm = nlopt.LN_BOBYQA if self.derivative_free else nlopt.LD_LBFGS
            local = nlopt.opt(local_algorithm, problem.size)
            local.set_ftol_abs(options["tolerance"] * NLOPT_ENERGY_SHARE)
            local.set_xtol_abs(options["step_tolerance"])
            opt.set_local_optimizer(local)

    def _add_constraints(self, opt, problem, at, options):
        sample = at(np.zeros(problem.size))[0].memory["constraints"]
        tolerance = options["constraint_tolerance"] * NLOPT_CONSTRAINT_SHARE
        rows = _row_space(sample.equality_jacobian.toarray())

        def equality(result, x, grad):
            iterate, chart = at(x)
            constraints = iterate.memory["constraints"]
            result[:] = rows.T @ constraints.equality
            if grad.size:
                grad[:] = rows.T @ (constraints.equality_jacobian @ chart).toarray()

        def inequality(result, x, grad):
            iterate, chart = at(x)
            constraints = iterate.memory["constraints"]
            result[:] = -constraints.inequality
            if grad.size:
                grad[:] = -(constraints.inequality_jacobian @ chart).toarray()

        if rows.shape[1]:
            opt.add_equality_mconstraint(equality, np.full(rows.shape[1], tolerance))
        if sample.inequality.size:
            opt.add_inequality_mconstraint(inequality, np.full(sample.inequality.size, tolerance))


def _improves(iterate, best, tolerance):
    """Lower violation while the hard constraints are violated, lower energy once they hold."""
    if best.violation > tolerance:
        return iterate.violation < best.violation or (
            iterate.violation <= tolerance and iterate.energy < best.energy
        )
    return iterate.violation <= tolerance and iterate.energy < best.energy


def _row_space(jacobian):
    """Orthonormal ``(m, r)`` basis of the range of an ``(m, n)`` equality Jacobian.

    nlopt takes at most ``n`` equalities and wants them independent; a mate alone has
    six rows of rank five, and a closed loop is redundant as a whole. The equalities
    are handed over as their components on this basis, fixed at the start: near a
    consistent solution the two sets define the same manifold.
    """
    if jacobian.shape[0] == 0:
        return np.zeros((0, 0))
    u, singular, _ = np.linalg.svd(jacobian, full_matrices=False)
    rank = int(np.sum(singular > ROW_SPACE_RANK * max(1.0, singular.max(initial=0.0))))
    return u[:, :rank]


_NLOPT_ERRORS = (RuntimeError, ValueError, getattr(nlopt, "nlopt", nlopt).exception)

_CODES = {
    nlopt.SUCCESS: "success",
    nlopt.STOPVAL_REACHED: "stopval reached",
    nlopt.FTOL_REACHED: "ftol reached",
    nlopt.XTOL_REACHED: "xtol reached",
    nlopt.MAXEVAL_REACHED: "maximum evaluations reached",
    nlopt.MAXTIME_REACHED: "maximum time reached",
}
