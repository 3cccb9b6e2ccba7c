import numpy as np
import trimesh

from assembly.fitting.sites import FLANGE, site_scan
from energies.implicit import MeshImplicit
from tests.scripts.test_make_pipe_parts import load_script


def test_the_two_way_fit_finds_a_flange_face_in_a_site_scan():
    bench = load_script("bench_site_fit")
    flange = trimesh.load(FLANGE, force="mesh")
    site = site_scan(seed=3)
    centre, normal = site.centres[0], site.normals[0]
    region = site.points[np.linalg.norm(site.points - centre, axis=1) <= 200.0]
    forward, _, both = bench.poses(flange, MeshImplicit(flange), region)
    millimetres, degrees = bench.face_error(both, centre, normal)
    assert millimetres < 0.5 and degrees < 0.2
    assert bench.face_error(forward, centre, normal)[0] > 2.0  # the unseen faces bias it
