"""Catalogue dimensions of steel pipe and butt-welding elbows, in millimetres.

Outside diameters and nominal walls of ASME B36.10 (welded and seamless wrought steel
pipe) for NPS 1/2 to 12 in schedules 10, 40 and 80, from the standard's inch values
(times 25.4); centre-line radii of ASME B16.9 90-degree elbows: long radius 1.5 times
the nominal size (1.5 in for NPS 1/2), short radius 1.0 times it (NPS 1 and up).
"""

INCH = 25.4
SIZES = ("1/2", "3/4", "1", "1-1/4", "1-1/2", "2", "2-1/2", "3", "3-1/2", "4", "5", "6", "8")
SIZES += ("10", "12")
NOMINAL_INCHES = dict(
    zip(SIZES, (0.5, 0.75, 1, 1.25, 1.5, 2, 2.5, 3, 3.5, 4, 5, 6, 8, 10, 12), strict=True)
)
OUTSIDE_INCHES = dict(
    zip(
        SIZES,
        (0.840, 1.050, 1.315, 1.660, 1.900, 2.375, 2.875, 3.500, 4.000, 4.500, 5.563, 6.625,
         8.625, 10.750, 12.750),
        strict=True,
    )
)  # fmt: skip
WALL_INCHES = {
    "10": (0.083, 0.083, 0.109, 0.109, 0.109, 0.109, 0.120, 0.120, 0.120, 0.120, 0.134, 0.134,
           0.148, 0.165, 0.180),
    "40": (0.109, 0.113, 0.133, 0.140, 0.145, 0.154, 0.203, 0.216, 0.226, 0.237, 0.258, 0.280,
           0.322, 0.365, 0.406),
    "80": (0.147, 0.154, 0.179, 0.191, 0.200, 0.218, 0.276, 0.300, 0.318, 0.337, 0.375, 0.432,
           0.500, 0.594, 0.688),
}  # fmt: skip
SCHEDULES = tuple(WALL_INCHES)
RADII = {"long": 1.5, "short": 1.0}  # times the nominal size
LONG_RADIUS_HALF_INCH = 1.5  # inches: B16.9's long-radius elbow of NPS 1/2


def section(size: str, schedule: str = "40") -> tuple[float, float]:
    """``(outside diameter, wall)`` in mm of pipe ``size`` (NPS as text) and ``schedule``."""
    if size not in OUTSIDE_INCHES:
        raise ValueError(f"unknown nominal size {size!r}; known: {', '.join(SIZES)}")
    if schedule not in WALL_INCHES:
        raise ValueError(f"unknown schedule {schedule!r}; known: {', '.join(SCHEDULES)}")
    wall = WALL_INCHES[schedule][SIZES.index(size)]
    return OUTSIDE_INCHES[size] * INCH, wall * INCH


def elbow_radius(size: str, radius: str | float = "long") -> float:
    """The centre-line radius (mm) of an elbow of ``size``: ``"long"``, ``"short"`` or a
    number of millimetres (at least the pipe's outside radius)."""
    outside, _ = section(size)
    if isinstance(radius, str):
        if radius not in RADII:
            raise ValueError(f"unknown radius {radius!r}; known: long, short, or millimetres")
        if radius == "short" and NOMINAL_INCHES[size] < 1:
            raise ValueError(f"short-radius elbows start at NPS 1, not {size}")
        if radius == "long" and size == "1/2":
            return LONG_RADIUS_HALF_INCH * INCH
        return RADII[radius] * NOMINAL_INCHES[size] * INCH
    if not radius > outside / 2:
        raise ValueError(
            f"a radius of {radius} mm is inside the pipe (outside radius {outside / 2})"
        )
    return float(radius)
