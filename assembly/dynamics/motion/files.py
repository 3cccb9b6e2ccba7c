"""The files of a motion: ``motion.csv``, ``motion.glb`` (a glTF animation) and the report.

Times are global: flight ``k`` runs from ``k T`` to ``(k + 1) T``. ``motion.csv`` has a
row per moving part and sample, ``part,t,x,y,z,qx,qy,qz,qw``: the translation and the
rotation (quaternion, scalar last) of its ``world_from_part``, numbers in full.
"""

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from assembly.core.part import Part
from assembly.core.status import Status
from assembly.dynamics.motion.plan import Motion
from assembly.io.gltf import glb_bytes

NEWTON = 1e-3  # kg mm / s^2 in newtons


def _times(motion, flight):
    n = len(flight.solved.path.translations)
    return flight.order * motion.duration + np.linspace(0.0, motion.duration, n)


def motion_csv(motion: Motion) -> str:
    """The text of ``motion.csv``: a row per moving part and sample."""
    lines = ["part,t,x,y,z,qx,qy,qz,qw"]
    for flight in motion.flights:
        path = flight.solved.path
        quaternions = Rotation.from_matrix(path.rotations).as_quat()
        for t, x, q in zip(_times(motion, flight), path.translations, quaternions, strict=True):
            numbers = ",".join(repr(float(v)) for v in (t, *x, *q))
            lines.append(f"{flight.part},{numbers}")
    return "\n".join(lines) + "\n"


def motion_glb(parts: Sequence[Part], poses: Mapping[str, npt.ArrayLike], motion: Motion) -> bytes:
    """The scene at the final poses, the moving parts animated over the whole motion:
    each holds its start until its slot, flies, and rests in place after."""
    index = {part.name: k for k, part in enumerate(parts)}
    total = max(len(motion.flights), 1) * motion.duration
    tracks = {}
    for flight in motion.flights:
        path = flight.solved.path
        times = _times(motion, flight)
        quaternions = Rotation.from_matrix(path.rotations).as_quat()
        translations, keys = path.translations, times
        if times[0] > 0:
            keys = np.concatenate([[0.0], keys])
            translations = np.concatenate([translations[:1], translations])
            quaternions = np.concatenate([quaternions[:1], quaternions])
        if times[-1] < total:
            keys = np.concatenate([keys, [total]])
            translations = np.concatenate([translations, translations[-1:]])
            quaternions = np.concatenate([quaternions, quaternions[-1:]])
        tracks[index[flight.part]] = (keys, translations, quaternions)
    matrices = np.array([np.asarray(poses[part.name], dtype=float) for part in parts])
    return glb_bytes(parts, matrices, tracks)


def motion_report(motion: Motion, seconds: float) -> dict[str, Any]:
    """``report.json`` of a motion: per part its order, direction, effort (N^2 s, with
    torques over the length scale in m), smallest clearance on the fine grid and of the
    straight interpolation (mm), seconds and status; mass properties; the stuck parts."""
    flights = []
    for flight in motion.flights:
        body = motion.bodies[flight.part]
        flights.append(
            {
                "part": flight.part,
                "order": flight.order,
                "direction": [float(v) for v in flight.direction],
                "effort": flight.solved.effort * NEWTON**2,
                "clearance": flight.clearance,
                "straight_clearance": flight.straight_clearance,
                "iterations": flight.solved.iterations,
                "seconds": flight.seconds,
                "status": flight.status,
                "mass": body.mass,
                "center_of_mass": body.com.tolist(),
                "inertia": body.inertia.tolist(),
                "length": body.length,
            }
        )
    failed = [f for f in motion.flights if f.status is not Status.CONVERGED]
    status = failed[0].status if failed else Status.CONVERGED
    if motion.stuck:
        status = Status.STUCK
    return {
        "command": "motion",
        "status": status,
        "seconds": seconds,
        "duration": motion.duration,
        "samples": motion.samples,
        "units": {"length": "mm", "mass": "kg", "time": "s", "effort": "N^2 s"},
        "parts": flights,
        "stuck": motion.stuck,
    }
