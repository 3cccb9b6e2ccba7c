import numpy as np
import trimesh

from assembly.fitting.sites import FLANGE, site_scan
from tests.scripts.test_make_pipe_parts import load_script


def test_the_bench_measures_a_flange_face_in_a_site_scan():
    bench = load_script("bench_site_fit")
    site = site_scan(seed=3)
    centre, normal = site.centres[0], site.normals[0]
    region = site.points[np.linalg.norm(site.points - centre, axis=1) <= 200.0]
    forward, _ = bench.poses(trimesh.load(FLANGE, force="mesh"), region)
    millimetres, degrees = bench.face_error(forward, centre, normal)
    assert millimetres < 0.5 and degrees < 0.2
