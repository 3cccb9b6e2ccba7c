"""What a route may miss by at its joints, and what a solution misses by."""

from typing import NamedTuple

from assembly.core.problem import Problem
from assembly.core.state import State


class Fabrication(NamedTuple):
    """What a fitter can take up at a joint: ``length`` (length units) between the
    ports' origins and ``angle`` (radians) between their axes."""

    length: float
    angle: float


class Misfit(NamedTuple):
    """What a solution's worst joints miss by: ``length`` (length units) and ``angle``
    (radians), each the largest over the constraints."""

    length: float
    angle: float

    def within(self, fabrication: Fabrication) -> bool:
        """Whether a fitter can take it up."""
        return self.length <= fabrication.length and self.angle <= fabrication.angle


def misfit_of(problem: Problem, state: State) -> Misfit:
    """What the worst joints of a solution miss by (``Problem.instance_errors``)."""
    largest = {"position": 0.0, "angle": 0.0}
    for errors in problem.instance_errors(state):
        for name in largest:
            values = getattr(errors, name)
            if values is not None and values.size:
                largest[name] = max(largest[name], float(values.max()))
    return Misfit(largest["position"], largest["angle"])
