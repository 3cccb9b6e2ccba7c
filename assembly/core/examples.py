"""Programmatic pipe assemblies: chains, rings and a rectangular loop of mated parts.

Parts here are simple stand-ins (a cylinder for a pipe, a box for an elbow or a wedge);
only their ports matter to the mates. Each builder places the parts where the mates
hold, then moves every free part away by a random rigid motion, so that a solver has
work to do and the exact answer is known.
"""

import functools
from typing import cast

import numpy as np
import trimesh

from assembly.core.part import Part, Port
from assembly.core.problem import Problem
from energies.rotations import exp
from energies.terms import Mate

FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # half a turn about the port's up vector


def port_frame(port: Port) -> np.ndarray:
    """``part_from_port`` (4, 4): x = up, z = axis, origin at the port's origin."""
    frame = np.eye(4)
    frame[:3, 0] = port.up
    frame[:3, 1] = np.cross(port.axis, cast(np.ndarray, port.up))  # a port frame needs an up
    frame[:3, 2] = port.axis
    frame[:3, 3] = port.origin
    return frame


def mated_pose(
    world_from_a: np.ndarray, port_a: Port, port_b: Port, twist: float = 0.0, gap: float = 0.0
) -> np.ndarray:
    """``world_from_part`` of ``b`` that mates ``port_b`` to ``port_a``: ``twist`` (radians)
    and ``gap`` as the ``mate`` constraint reads them (``energies.terms.Mate``)."""
    turn = np.eye(4)
    c, s = np.cos(twist), np.sin(twist)
    turn[:2, :2] = [[c, -s], [s, c]]
    turn[2, 3] = gap
    return world_from_a @ port_frame(port_a) @ turn @ FLIP @ np.linalg.inv(port_frame(port_b))


@functools.cache
def _cylinder(length, radius):
    """One shared mesh per size: the parts of an example hold it read-only."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length)
    mesh.apply_translation([0.0, 0.0, length / 2])
    return mesh


@functools.cache
def _box(x, y, z, shift):
    mesh = trimesh.creation.box(extents=(x, y, z))
    mesh.apply_translation(shift)
    return mesh


def pipe(name: str, length: float, radius: float = 0.1) -> Part:
    """A straight pipe along +z from 0 to ``length``; ports ``a`` (bottom) and ``b`` (top)."""
    mesh = _cylinder(length, radius)
    ports = {
        "a": Port.make([0, 0, 0], [0, 0, -1], up=[1, 0, 0]),
        "b": Port.make([0, 0, length], [0, 0, 1], up=[1, 0, 0]),
    }
    return Part(name, mesh, ports=ports)


def elbow(name: str, bend_radius: float, radius: float = 0.1) -> Part:
    """A 90 degree elbow: in along +z at the origin, out along +x at ``(R, 0, R)``."""
    side = bend_radius + 2 * radius
    mesh = _box(side, 2 * radius, side, (bend_radius / 2, 0.0, bend_radius / 2))
    ports = {
        "a": Port.make([0, 0, 0], [0, 0, -1], up=[1, 0, 0]),
        "b": Port.make([bend_radius, 0, bend_radius], [1, 0, 0], up=[0, 0, -1]),
    }
    return Part(name, mesh, ports=ports)


def wedge(name: str, length: float, turn: float, radius: float = 0.1) -> Part:
    """A segment whose outlet axis turns by ``turn`` radians about y: ``n`` of them close a ring."""
    mesh = _box(2 * radius, 2 * radius, length, (0.0, 0.0, length / 2))
    ports = {
        "a": Port.make([0, 0, 0], [0, 0, -1], up=[1, 0, 0]),
        "b": Port.make(
            [0, 0, length], [np.sin(turn), 0, np.cos(turn)], up=[np.cos(turn), 0, -np.sin(turn)]
        ),
    }
    return Part(name, mesh, ports=ports)


def _assemble(parts, closed, perturb_deg, perturb_length, seed, twist):
    """Place parts mated in sequence, fix the first, perturb the rest; add the mates.

    With ``twist`` the mates also hold the ports' up vectors together (twist 0); without,
    each mate leaves the spin about its axis free.
    """
    parts[0].fixed = True
    for previous, part in zip(parts, parts[1:], strict=False):
        part.world_from_part = mated_pose(
            previous.world_from_part, previous.ports["b"], part.ports["a"]
        )
    solution = {part.name: part.world_from_part.copy() for part in parts}
    rng = np.random.default_rng(seed)
    for part in parts[1:]:
        axis = rng.normal(size=3)
        angle = np.radians(perturb_deg) * rng.uniform(0.5, 1.0)
        shift = rng.normal(size=3)
        shift *= perturb_length * rng.uniform(0.5, 1.0) / np.linalg.norm(shift)
        moved = part.world_from_part.copy()
        moved[:3, :3] = exp(axis / np.linalg.norm(axis) * angle) @ moved[:3, :3]
        moved[:3, 3] += shift
        part.world_from_part = moved
    problem = Problem(parts)
    pairs = list(zip(parts, parts[1:], strict=False)) + ([(parts[-1], parts[0])] if closed else [])
    a = [p.ports["b"] for p, _ in pairs]
    b = [q.ports["a"] for _, q in pairs]
    ups = ([p.up for p in a], [q.up for q in b], 0.0) if twist else ()
    problem.add(
        Mate(
            [p.origin for p in a],
            [p.axis for p in a],
            [p.origin for p in b],
            [p.axis for p in b],
            *ups,
        ),
        ([p.name for p, _ in pairs], [q.name for _, q in pairs]),
        label="mate",
    )
    return problem, solution


def rectangular_loop(
    length_x: float = 2.0,
    length_y: float = 1.0,
    bend_radius: float = 0.3,
    perturb_deg: float = 12.0,
    perturb_length: float = 0.25,
    seed: int = 0,
    twist: bool = True,
) -> tuple[Problem, dict[str, np.ndarray]]:
    """Four straight pipes and four elbows closing a rectangle; returns ``(problem, solution)``.

    ``solution`` maps part names to their assembled ``world_from_part``. Without
    ``twist`` the planar loop is a singular configuration: besides the spins of the
    free pipes it has two freedoms that are free to first order and stiff only to
    second order, so that first-order methods converge slowly at the end.
    """
    parts = []
    for i, length in enumerate((length_x, length_y, length_x, length_y)):
        parts += [pipe(f"pipe{i}", length), elbow(f"elbow{i}", bend_radius)]
    return _assemble(parts, True, perturb_deg, perturb_length, seed, twist)


def chain(
    count: int,
    length: float = 1.0,
    perturb_deg: float = 12.0,
    perturb_length: float = 0.25,
    seed: int = 0,
    twist: bool = False,
) -> tuple[Problem, dict[str, np.ndarray]]:
    """``count`` straight pipes mated end to end, the first fixed."""
    parts = [pipe(f"pipe{i}", length) for i in range(count)]
    return _assemble(parts, False, perturb_deg, perturb_length, seed, twist)


def ring(
    count: int,
    length: float = 1.0,
    perturb_deg: float = 12.0,
    perturb_length: float = 0.25,
    seed: int = 0,
    twist: bool = True,
) -> tuple[Problem, dict[str, np.ndarray]]:
    """``count`` wedges, each turning by 360/count degrees, mated into a closed ring."""
    parts = [wedge(f"wedge{i}", length, 2 * np.pi / count) for i in range(count)]
    return _assemble(parts, True, perturb_deg, perturb_length, seed, twist)
