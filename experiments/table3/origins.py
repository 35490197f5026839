"""Where the model's origin can be: the corners of the box of the stand-in's vertices, the box's centre and the
vertices' centroid. The origin moves every translation sd and no rotation one (docs/design.md, Sec. 15)."""

from itertools import product

import numpy as np


def corner_name(at_high: tuple[bool, bool, bool]) -> str:
    """`corner` for the box's lowest corner, `corner_xz` for the one at the largest x and z (lowest y)."""
    axes = "".join(a for a, high in zip("xyz", at_high, strict=True) if high)
    return f"corner_{axes}" if axes else "corner"


def box_origins(vertices: np.ndarray) -> dict[str, np.ndarray]:
    """Every origin by name, in the vertices' coordinates: the box's eight corners (`corner_name`, in the order of
    `itertools.product`), `box_centre` and `centroid`."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    corners = {
        corner_name(at_high): np.where(np.array(at_high), high, low) for at_high in product([False, True], repeat=3)
    }
    return corners | {"box_centre": (low + high) / 2, "centroid": vertices.mean(axis=0)}
