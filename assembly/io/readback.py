"""Output folders read back (``view``, ``motion OUT``), each file checked as it is read:
a missing, damaged or foreign file is an ``InputError`` naming it, never a traceback."""

import json
from pathlib import Path

import numpy as np
import trimesh

from assembly.core.errors import InputError
from assembly.core.part import Part, checked_mesh
from assembly.core.poses import check_rigid


def needed(folder: Path, name: str) -> Path:
    """``folder / name``; an ``InputError`` where it is not a file."""
    if not (folder / name).is_file():
        raise InputError(folder, name, "not found; the folder holds no complete run")
    return folder / name


def read_report(folder: Path) -> dict:
    """``report.json`` of an output folder, as a table."""
    path = folder / "report.json"
    if not path.is_file():
        raise InputError(folder, "report.json", "not found; the folder holds no command's output")
    try:
        report = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise InputError(path, "report.json", f"not JSON: {error}") from None
    if not isinstance(report, dict):
        raise InputError(path, "report.json", "not a table")
    return report


def read_poses(folder: Path) -> dict[str, np.ndarray]:
    """``{part: world_from_part (4, 4)}`` of a folder's ``poses.json``; an ``InputError``
    where it is not JSON or a pose is not a rigid transform of finite numbers."""
    path = needed(folder, "poses.json")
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


def read_scene_parts(
    folder: Path, names: list[str], scene_name: str = "assembly.glb"
) -> list[Part]:
    """The parts named ``names`` of a folder's glTF scene, each in its own frame."""
    path = needed(folder, scene_name)
    try:
        scene = trimesh.load(path, force="scene")
        return [
            Part(name, checked_mesh(scene.geometry[scene.graph[name][1]]))
            for name in names
            if name in scene.graph.nodes
        ]
    except Exception as error:  # trimesh raises many kinds on a damaged file
        raise InputError(path, "scene", f"cannot read: {error}") from None


def read_scene(folder: Path, scene_name: str) -> tuple[list[Part], dict[str, np.ndarray]]:
    """The parts of a folder's glTF scene and their poses (``{part: world_from_part
    (4, 4)}``, the nodes' matrices): the scene of a motion's end."""
    path = needed(folder, scene_name)
    try:
        scene = trimesh.load(path, force="scene")
        names = [node for node in scene.graph.nodes_geometry]
        parts = [Part(name, checked_mesh(scene.geometry[scene.graph[name][1]])) for name in names]
        poses = {name: np.asarray(scene.graph[name][0], dtype=float) for name in names}
    except Exception as error:  # trimesh raises many kinds on a damaged file
        raise InputError(path, "scene", f"cannot read: {error}") from None
    for name, pose in poses.items():
        try:
            check_rigid(pose)
        except ValueError as error:
            raise InputError(path, name, str(error)) from None
    return parts, poses
