"""The README's pictures in docs/, made by the commands the README shows.

    python scripts/make_figures.py

``demo.png`` and ``demo_path.png`` (the first, an early and the last frame of
``assembly.gif``) from ``assemble demo``; ``closure.png`` from ``assemble demo
closure``; ``motion.png`` (four frames of ``motion.gif``) from ``assemble motion
meshes/demo.toml``; ``fit.png`` from ``assemble fit`` of the scan
that ``scripts/make_fit_example.py`` makes (seed 0); ``spacetime.png`` and ``forces.png``
from ``assemble spacetime meshes/flight_obstacles.toml --render``. (``rosenbrock.png``
comes from ``scripts/rosenbrock.py``.)
"""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
REAL = ROOT / "meshes" / "real"
PATH_FRAMES = (0, 6, -1)  # of assembly.gif: the rough layout, an early step, the result
MOTION_FRAMES = (0, 40, 80, -1)  # of motion.gif: exploded, two stages, assembled


def assemble(*args, cwd):
    subprocess.run([sys.executable, "-m", "assembly", *map(str, args)], cwd=cwd, check=True)


def frames_side_by_side(gif, picks):
    with Image.open(gif) as animation:
        count = animation.n_frames
        images = []
        for pick in picks:
            animation.seek(pick % count)
            images.append(np.asarray(animation.convert("RGB")))
    return Image.fromarray(np.hstack(images))


def main():
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        assemble("demo", "-o", work / "demo", cwd=work)
        shutil.copy(work / "demo" / "assembly.png", DOCS / "demo.png")
        frames_side_by_side(work / "demo" / "assembly.gif", PATH_FRAMES).save(
            DOCS / "demo_path.png"
        )
        subprocess.run(
            [sys.executable, ROOT / "scripts" / "make_fit_example.py", "-o", "fandisk_scan.ply"],
            cwd=work,
            check=True,
        )
        assemble("fit", "fandisk_scan.ply", REAL / "fandisk.obj", "--render", cwd=work)
        shutil.copy(work / "out" / "fit.png", DOCS / "fit.png")
        assemble("demo", "closure", "-o", work / "closure", cwd=work)
        shutil.copy(work / "closure" / "assembly.png", DOCS / "closure.png")
        assemble("motion", ROOT / "meshes" / "demo.toml", "-o", work / "motion", cwd=work)
        gif = work / "motion" / "motion.gif"
        frames_side_by_side(gif, MOTION_FRAMES).save(DOCS / "motion.png")
        flight = ROOT / "meshes" / "flight_obstacles.toml"
        assemble("spacetime", flight, "-o", work / "flight", "--render", cwd=work)
        shutil.copy(work / "flight" / "trajectory.png", DOCS / "spacetime.png")
        shutil.copy(work / "flight" / "forces.png", DOCS / "forces.png")
    names = "demo.png, demo_path.png, closure.png, motion.png, fit.png, spacetime.png, forces.png"
    print(f"wrote {names} in {DOCS}")


if __name__ == "__main__":
    main()
