"""A closed polyhedral surface with the features the estimators use: vertices, face normals, edge directions."""

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Polyhedron:
    """Vertices (V, 3) and faces as vertex loops, counter-clockwise seen from outside (so normals point out)."""

    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]

    @cached_property
    def edges(self) -> np.ndarray:
        """Each undirected edge once, as (E, 2) vertex indices."""
        pairs = {tuple(sorted((f[i], f[(i + 1) % len(f)]))) for f in self.faces for i in range(len(f))}
        return np.array(sorted(pairs))

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Outward unit normals (F, 3), from Newell's formula (exact for planar, possibly non-convex faces)."""
        normals = []
        for face in self.faces:
            loop = self.vertices[list(face)]
            normals.append(np.cross(loop, np.roll(loop, -1, axis=0)).sum(axis=0))
        normals = np.array(normals)
        return normals / np.linalg.norm(normals, axis=1, keepdims=True)

    @cached_property
    def edge_directions(self) -> np.ndarray:
        """Unit direction (E, 3) of each edge, from its lower- to its higher-numbered vertex."""
        d = self.vertices[self.edges[:, 1]] - self.vertices[self.edges[:, 0]]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @cached_property
    def triangles(self) -> np.ndarray:
        """A fan-free triangulation (T, 3) of the faces by ear clipping, keeping each face's orientation."""
        out = []
        for face, normal in zip(self.faces, self.face_normals, strict=True):
            out.extend(_ear_clip(self.vertices, list(face), normal))
        return np.array(out)

    @property
    def volume(self) -> float:
        """Signed volume (divergence theorem): positive when the faces are oriented outwards."""
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6)

    def sample_surface(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """`count` points uniformly distributed over the surface, with the outward normal at each."""
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        areas = np.linalg.norm(np.cross(b - a, c - a), axis=1) / 2
        chosen = rng.choice(len(areas), size=count, p=areas / areas.sum())
        u, v = rng.random((2, count))
        flip = u + v > 1
        u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
        points = a[chosen] + u[:, None] * (b - a)[chosen] + v[:, None] * (c - a)[chosen]
        normals = np.cross(b - a, c - a)[chosen]
        return points, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _ear_clip(vertices: np.ndarray, loop: list[int], normal: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangulate one planar simple polygon (counter-clockwise about `normal`)."""
    triangles = []
    loop = list(loop)
    while len(loop) > 3:
        for i in range(len(loop)):
            prev, here, nxt = loop[i - 1], loop[i], loop[(i + 1) % len(loop)]
            a, b, c = vertices[prev], vertices[here], vertices[nxt]
            if np.dot(np.cross(b - a, c - b), normal) <= 0:
                continue  # reflex corner
            others = [vertices[j] for j in loop if j not in (prev, here, nxt)]
            if any(_inside(p, a, b, c, normal) for p in others):
                continue
            triangles.append((prev, here, nxt))
            del loop[i]
            break
        else:
            raise ValueError("face is not a simple planar polygon")
    triangles.append(tuple(loop))
    return triangles


def _inside(p, a, b, c, normal) -> bool:
    return all(np.dot(np.cross(y - x, p - x), normal) >= 0 for x, y in ((a, b), (b, c), (c, a)))
