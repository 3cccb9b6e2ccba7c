"""Write the demo specs meshes/demo.toml (mates listed) and meshes/demo_snap.toml (snapped).

    python scripts/make_demo.py

A rectangular pipe loop in a vertical plane, standing on a weld-neck flange seated
on a plate: 4 long-radius elbows, 2 equal tees, 5 weld-neck flanges (a bolted pair in
each upright), 2 elbows of 45 degrees, a concentric reducer and 11 straight pipes; a
fixed support touches the bottom run. Between their elbows the runs are 627 mm long
(pipe 250 + tee 127 + pipe 250) and the uprights 624 mm (pipe 250 + two flanges 124 +
pipe 250), so opposite sides match and the loop closes. Parts are placed where the
mates hold, then each free part is moved by a few degrees and millimetres (fixed
seed), so that the solver has work to do. Both files hold the same layout;
demo_snap.toml lists no mates and sets ``snap``, so that ports find their partners.
Every mate has the ``twist`` of the assembled loop, as snapping gives it, so that no
part is left to spin about its axis: only the flange seated on the plate may slide.
"""

from pathlib import Path

import numpy as np

from assembly.core.examples import mated_pose
from assembly.core.part import Port
from assembly.spec import read_toml
from assembly.spec.snap import TWIST_STEP_DEG, nearest_twist
from energies.rotations import exp, log

MESHES = Path(__file__).resolve().parents[1] / "meshes"

# (part, mesh stem, parent port "part.port", own port): each part is placed by mating
# its own port to the parent's; the first is placed by hand.
TREE = [
    ("base_flange", "flange_weld_neck", None, None),
    ("riser", "pipe_straight_100", "base_flange.weld", "inlet"),
    ("tee_bottom", "tee_equal", "riser.outlet", "branch"),
    ("pipe_a2", "pipe_straight_250", "tee_bottom.outlet", "inlet"),
    ("elbow_2", "elbow_90", "pipe_a2.outlet", "inlet"),
    ("pipe_b1", "pipe_straight_250", "elbow_2.outlet", "inlet"),
    ("flange_a", "flange_weld_neck", "pipe_b1.outlet", "weld"),
    ("flange_b", "flange_weld_neck", "flange_a.face", "face"),
    ("pipe_b2", "pipe_straight_250", "flange_b.weld", "inlet"),
    ("elbow_3", "elbow_90", "pipe_b2.outlet", "inlet"),
    ("pipe_c2", "pipe_straight_250", "elbow_3.outlet", "inlet"),
    ("tee_top", "tee_equal", "pipe_c2.outlet", "inlet"),
    ("pipe_c1", "pipe_straight_250", "tee_top.outlet", "inlet"),
    ("elbow_4", "elbow_90", "pipe_c1.outlet", "inlet"),
    ("pipe_d1", "pipe_straight_250", "elbow_4.outlet", "inlet"),
    ("flange_c", "flange_weld_neck", "pipe_d1.outlet", "weld"),
    ("flange_d", "flange_weld_neck", "flange_c.face", "face"),
    ("pipe_d2", "pipe_straight_250", "flange_d.weld", "inlet"),
    ("elbow_1", "elbow_90", "pipe_d2.outlet", "inlet"),
    ("pipe_a1", "pipe_straight_250", "elbow_1.outlet", "inlet"),
    ("vent_1", "pipe_straight_100", "tee_top.branch", "inlet"),
    ("bend_1", "elbow_45", "vent_1.outlet", "inlet"),
    ("vent_2", "pipe_straight_100", "bend_1.outlet", "inlet"),
    ("bend_2", "elbow_45", "vent_2.outlet", "inlet"),
    ("reducer", "reducer_concentric", "bend_2.outlet", "inlet"),
]
CLOSING = ("pipe_a1.outlet", "tee_bottom.inlet")
# placed half a turn about the mated port's axis: the loop rises from the bottom run,
# and the branch of the top tee points out of the loop (the pipe after it turns back,
# so that the loop stays in its plane)
SPUN = {"pipe_a2", "tee_top", "pipe_c1"}
FLIP_UP = np.diag([-1.0, -1.0, 1.0, 1.0])  # half a turn about the port axis


def ports_of(stem):
    table = read_toml(MESHES / f"{stem}.features.toml")["ports"]
    return {n: Port.make(p["origin"], p["axis"], p["up"]) for n, p in table.items()}


def layout():
    """Assembled ``world_from_part`` of every part of the tree."""
    ports = {name: ports_of(stem) for name, stem, _, _ in TREE}
    poses = {"base_flange": np.eye(4)}
    for name, _, parent, own in TREE[1:]:
        parent_part, parent_port = parent.split(".")
        pose = mated_pose(poses[parent_part], ports[parent_part][parent_port], ports[name][own])
        poses[name] = _spin(pose, ports[name][own]) if name in SPUN else pose
    return poses, ports


def _spin(pose, port):
    """``pose`` turned by half a turn about ``port``'s axis."""
    frame = np.eye(4)
    frame[:3, 2] = port.axis
    frame[:3, 0] = port.up
    frame[:3, 1] = np.cross(port.axis, port.up)
    frame[:3, 3] = port.origin
    return pose @ frame @ FLIP_UP @ np.linalg.inv(frame)


def perturbed(poses, degrees, millimetres, seed=7):
    rng = np.random.default_rng(seed)
    out = {}
    for name, pose in poses.items():
        if name == "base_flange":
            out[name] = pose.copy()
            continue
        axis = rng.normal(size=3)
        turn = exp(axis / np.linalg.norm(axis) * np.radians(degrees) * rng.uniform(0.3, 1.0))
        moved = pose.copy()
        moved[:3, :3] = turn @ pose[:3, :3]
        moved[:3, 3] += rng.normal(size=3) / np.sqrt(3) * millimetres
        out[name] = moved
    out["base_flange"][:3, 3] += [8.0, -5.0, 12.0]
    return out


def _numbers(v):
    return "[" + ", ".join(f"{x:.4f}" for x in v) + "]"


def twist_of(poses, ports, a, b):
    """The twist (degrees) of the mate ``a``-``b`` in the assembled ``poses``."""
    (part_a, port_a), (part_b, port_b) = a.split("."), b.split(".")
    rotation_a, rotation_b = poses[part_a][:3, :3], poses[part_b][:3, :3]
    return nearest_twist(
        rotation_a @ ports[part_a][port_a].axis,
        rotation_a @ ports[part_a][port_a].up,
        rotation_b @ ports[part_b][port_b].up,
        TWIST_STEP_DEG,
    )


def spec_text(poses, ports, with_mates, snap, assembled):
    lines = [
        "# The demo: a square 2-inch (DN 50) pipe loop standing on a flange, millimetres.",
        "# Generated by scripts/make_demo.py; positions are rough, the solver places the parts.",
        'name = "pipe loop demo"',
        'units = "mm"',
        "",
        "[solver]",
        'method = "newton"',
        "tolerance = 1e-12",
    ]
    if snap:
        lines.append(f"snap = {snap}")
    lines += ["", "[parts.plate]", 'mesh = "plate.stl"', "fixed = true"]
    lines += [
        "",
        "[parts.support]",
        'mesh = "support.stl"',
        "fixed = true",
        "position = [-200.0, 0.0, 0.0]",
    ]
    stems = {name: stem for name, stem, _, _ in TREE}
    for name, pose in poses.items():
        rotation = np.degrees(log(pose[:3, :3]))
        lines += [
            "",
            f"[parts.{name}]",
            f'mesh = "{stems[name]}.stl"',
            f"position = {_numbers(pose[:3, 3])}",
            f"rotation = {_numbers(rotation)}",
        ]
    lines += [
        "",
        "[[constraints]]",
        'type = "surface_contact"',
        'a = "base_flange.face"',
        'b = "plate.top"',
        "",
        "[[constraints]]",
        'type = "point_on_surface"',
        'point = "support.tip"',
        'surface = "pipe_a1.outer"',
    ]
    if with_mates:
        mates = [(parent, f"{name}.{own}") for name, _, parent, own in TREE[1:]] + [CLOSING]
        for a, b in mates:
            lines += ["", "[[constraints]]", 'type = "mate"', f'a = "{a}"', f'b = "{b}"']
            lines.append(f"twist = {twist_of(assembled, ports, a, b):g}")
    return "\n".join(lines) + "\n"


def main():
    poses, ports = layout()
    start = perturbed(poses, degrees=3.0, millimetres=12.0)
    (MESHES / "demo.toml").write_text(spec_text(start, ports, True, 0.0, poses))
    (MESHES / "demo_snap.toml").write_text(spec_text(start, ports, False, 40.0, poses))


if __name__ == "__main__":
    main()
