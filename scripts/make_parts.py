"""Make the shipped parts of issue 15: the UR5's cylinder mesh and raster, the Panda's ring.

Run from the repository root: ``python scripts/make_parts.py``. Writes
``robots/ur5/sand_part.stl`` (a cylinder of radius 0.3 m along y, its top at
z = 0.1 m, 256 facets round, made with trimesh) with ``robots/ur5/sand_raster.csv``
(a CAM zig-zag of five 0.25 m strokes on it, points and normals on the true
cylinder), and ``robots/panda/polish_ring.csv`` (41 points and normals on the
circle 0.5 rad from the top of the Panda's ball).
"""

from pathlib import Path

import numpy as np
import trimesh

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def write_cam(path: Path, rows: np.ndarray) -> None:
    """x, y, z, nx, ny, nz a line, with the header CAM exports carry."""
    lines = ["x,y,z,nx,ny,nz"] + [",".join(f"{v:.9f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def ur5_part(axis_x: float = 0.5, axis_z: float = -0.2, radius: float = 0.3) -> None:
    mesh = trimesh.creation.cylinder(radius=radius, height=0.5, sections=256)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # axis along y
    mesh.apply_translation([axis_x, 0.1, axis_z])
    assert mesh.is_watertight and mesh.volume > 0
    mesh.export(ROBOTS / "ur5" / "sand_part.stl")

    def point(theta: float, y: float) -> np.ndarray:
        n = np.array([np.sin(theta), 0.0, np.cos(theta)])
        return np.concatenate([np.array([axis_x, y, axis_z]) + radius * n, n])

    thetas = np.linspace(-0.2, 0.2, 5)  # the strokes, 0.1 rad (3 cm) apart round the cylinder
    rows: list[np.ndarray] = []
    for k, theta in enumerate(thetas):
        ys = np.linspace(0.0, 0.25, 11)[:: 1 if k % 2 == 0 else -1]
        stroke = [point(theta, y) for y in ys]
        rows += stroke  # the step before it added its inner points only: the corner is the stroke's first
        if k + 1 < len(thetas):  # the step to the next stroke: two points on the arc between
            rows += [point(t, ys[-1]) for t in np.linspace(theta, thetas[k + 1], 4)[1:-1]]
    write_cam(ROBOTS / "ur5" / "sand_raster.csv", np.array(rows))


def panda_ring(polar: float = 0.5) -> None:
    centre, radius = np.array([0.55, 0.0, 0.10]), 0.15
    psi = np.linspace(-1.2, 1.2, 41)  # round the front of the ball (x > 0.55), from -y to +y
    n = np.column_stack([np.sin(polar) * np.cos(psi), np.sin(polar) * np.sin(psi), np.full_like(psi, np.cos(polar))])
    write_cam(ROBOTS / "panda" / "polish_ring.csv", np.column_stack([centre + radius * n, n]))


if __name__ == "__main__":
    ur5_part()
    panda_ring()
