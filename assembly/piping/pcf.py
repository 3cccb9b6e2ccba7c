"""A piping component file (PCF, the text that isometric generators such as ISOGEN read)
of the solved parts of a kind: one ``PIPE`` or ``ELBOW`` record per part, world
coordinates in millimetres, bores as nominal diameters (DN).

Header: ``ISOGEN-FILES``, the ``UNITS-*`` records and ``PIPELINE-REFERENCE``. A pipe has
its two ``END-POINT`` records (inlet, outlet: ``x y z bore``); an elbow also its
``CENTRE-POINT``, where the centre lines of its two ends meet (``R tan(t/2)`` from each
end along it), and ``SKEY ELBW`` (a butt-welded elbow). Parts of a mesh file are left
out: their geometry is not the catalogue's.
"""

from collections.abc import Iterable, Mapping

import numpy as np
import numpy.typing as npt

from assembly.core.part import Part

# nominal diameter (DN, mm) of each nominal pipe size
DN = {"1/2": 15, "3/4": 20, "1": 25, "1-1/4": 32, "1-1/2": 40, "2": 50, "2-1/2": 65, "3": 80}
DN |= {"3-1/2": 90, "4": 100, "5": 125, "6": 150, "8": 200, "10": 250, "12": 300}
HEADER = (
    "ISOGEN-FILES ISOGEN.FLS",
    "UNITS-BORE MM",
    "UNITS-CO-ORDS MM",
    "UNITS-WEIGHT KGS",
    "UNITS-BOLT-DIA MM",
    "UNITS-BOLT-LENGTH MM",
)


def _point(pose, local):
    return np.asarray(pose)[:3, :3] @ local + np.asarray(pose)[:3, 3]


def _coordinates(point):
    return " ".join(f"{value + 0.0:.4f}" for value in np.round(point, 4))


def pcf_text(name: str, parts: Iterable[Part], poses: Mapping[str, npt.ArrayLike]) -> str | None:
    """The PCF of the parts of a kind among ``parts``, at ``poses`` ``{name: (4, 4)}``;
    ``None`` where there are none."""
    made = [part for part in parts if part.catalogue is not None]
    if not made:
        return None
    lines = [*HEADER, f"PIPELINE-REFERENCE {name}"]
    for part in made:
        pose, catalogue = poses[part.name], part.catalogue
        bore = f"{DN[catalogue['size']]:.1f}"
        ends = [_point(pose, part.ports[port].origin) for port in ("inlet", "outlet")]
        lines.append(catalogue["kind"].upper())
        lines += [f"    END-POINT {_coordinates(end)} {bore}" for end in ends]
        if catalogue["kind"] == "elbow":
            corner = catalogue["radius"] * np.tan(np.radians(catalogue["angle"]) / 2.0)
            lines.append(f"    CENTRE-POINT {_coordinates(_point(pose, [0.0, 0.0, corner]))}")
            lines.append("    SKEY ELBW")
        lines.append(
            f"    ITEM-DESCRIPTION {part.name} NPS {catalogue['size']} SCH {catalogue['schedule']}"
        )
    return "\n".join(lines) + "\n"
