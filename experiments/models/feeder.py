"""A stand-in for the "Feeder" of Walker, Shao & Volz (1991), Sec. 4 and Fig. 3.

The paper gives only its vertex count (32) and size (322 x 84 x 151 units); the geometry is not published,
and its counts of 50 surfaces and 48 edges cannot both hold for a closed polyhedron with 32 vertices (Euler:
V - E + F = 2 would need F = 18 with 48 edges). This reconstruction is a prism: a 16-corner profile in the
x-z plane, extruded 84 units along y, which gives exactly 32 vertices and 48 edges, with 18 faces. The
profile reads as a small parts feeder: a base plate, a stop block, a sloped chute and a back wall with a
mounting flange, with two chamfers. The model frame has its origin at a corner of the bounding box, as a CAD
model would; the paper does not say where its origin was, and the translation statistics depend on it.
"""

import numpy as np

from .polyhedron import Polyhedron

FEEDER_PROFILE = np.array(
    [  # (x, z), counter-clockwise seen from -y looking at the x-z plane with z up
        (0, 0),
        (322, 0),
        (322, 22),  # base plate
        (276, 22),
        (276, 50),
        (268, 58),
        (244, 58),
        (244, 22),  # stop block with a chamfer
        (168, 22),
        (64, 112),  # the chute's slope
        (64, 151),
        (38, 151),
        (30, 143),  # back wall with a chamfer
        (30, 48),
        (10, 48),
        (0, 38),  # mounting flange with a chamfer
    ],
    dtype=float,
)

FEEDER_DEPTH = 84.0


def feeder() -> Polyhedron:
    """The Feeder stand-in: 32 vertices in a 322 x 84 x 151 box, 18 outward-oriented faces, 48 edges."""
    n = len(FEEDER_PROFILE)
    front = np.column_stack([FEEDER_PROFILE[:, 0], np.zeros(n), FEEDER_PROFILE[:, 1]])
    back = front + np.array([0.0, FEEDER_DEPTH, 0.0])
    vertices = np.vstack([front, back])
    # The profile runs counter-clockwise about -y, so the front cap (y = 0, outward normal -y) keeps its
    # order and the back cap (outward +y) reverses it; side i joins profile edge i -> i+1 on both caps.
    front_cap = tuple(range(n))
    back_cap = tuple(n + i for i in reversed(range(n)))
    sides = tuple((i, n + i, n + (i + 1) % n, (i + 1) % n) for i in range(n))
    return Polyhedron(vertices, (front_cap, back_cap, *sides))
