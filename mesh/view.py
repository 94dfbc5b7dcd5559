"""A picture of a mesh for a person to check (matplotlib, imported only when used).

Two flat views of the quarter model's symmetry faces, drawn from the mesh's own facets: on the
left the cross-section ``z = 0`` (x to the right, y up, as in the FEM axes: the model is the
half ``x >= 0``), on the right the longitudinal section ``x = 0`` (z to the right, y up). Each
triangle is filled with the colour of its material (lining, each soil layer, named in the
legend), lighter inside the absorbing zone, with its edges; the boundary between the study area
and the absorbing zone is drawn in red, and the axes are in metres with equal scales.

Why flat views and not a 3D rendering: an off-screen VTK view needs an X server or OSMesa (it
warned "bad X server connection" on headless machines), mirrored x when seen along the axis
from the load side, and drew the inner lining surface edge-on as black slivers at the crown and
invert. The symmetry faces are where the mesh is read anyway: the lining, the layers, the
grading into the absorbing zone and the refined footprint at the invert all show there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["save_picture"]

#: (boundary of the quarter model, (horizontal, vertical) coordinate indices, axis labels, title)
_FACES = (("symmetry_z", (0, 1), ("x (m)", "y (m)"), "cross-section z = 0 (load plane)"),
          ("symmetry_x", (2, 1), ("z (m), along the tunnel", "y (m)"), "longitudinal section x = 0"))


def _face_polygons(tm, name: str, axes: tuple[int, int]):
    """Triangles of a boundary face in 2D, the material and absorbing depth of their elements."""
    mesh = tm.skfem
    facets = np.asarray(tm.boundaries[name])
    element = mesh.f2t[0, facets]
    points = mesh.p[list(axes)]
    polygons = points[:, mesh.facets[:, facets]].transpose(2, 1, 0)  # (nfacets, 3, 2)
    return polygons, np.asarray(tm.material)[element], np.asarray(tm.absorbing_depth_m)[element]


def _interface_edges(polygons: np.ndarray, absorbing: np.ndarray) -> np.ndarray:
    """Edges shared by a study triangle and an absorbing-zone triangle, shape (n, 2, 2)."""
    rounded = np.round(polygons, 9)
    owners: dict = {}
    for k, triangle in enumerate(rounded):
        for a, b in ((0, 1), (1, 2), (2, 0)):
            key = tuple(sorted((tuple(triangle[a]), tuple(triangle[b]))))
            owners.setdefault(key, []).append(k)
    edges = [key for key, ks in owners.items()
             if len(ks) == 2 and absorbing[ks[0]] != absorbing[ks[1]]]
    return np.array(edges, dtype=float).reshape(-1, 2, 2)


def save_picture(tm, path: str | Path, *, window_size: tuple[int, int] = (1500, 800)) -> Path:
    """Draw ``tm``'s symmetry faces to the image ``path`` (PNG), with legend, axes and scale.

    Parameters
    ----------
    tm : TunnelMesh
        The mesh.
    path : str or Path
        Output image.
    window_size : (int, int), default: (1500, 800)
        Pixels: the height, and the largest width (the width follows the faces' aspect).

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dpi = 120
    faces = [(face, coords, labels, title, _face_polygons(tm, face, coords))
             for face, coords, labels, title in _FACES if face in tm.boundaries]
    spans = [np.ptp(p[..., 0]) / max(np.ptp(p[..., 1]), 1e-12) for *_, (p, _, _) in faces]
    height = window_size[1] / dpi  # the width follows the faces' aspect, up to window_size[0]
    width = min(window_size[0] / dpi, max(10.0, 1.3 * sum(spans) * 0.68 * height + 1.5))
    fig = Figure(figsize=(width, height))
    axes = np.atleast_1d(fig.subplots(1, len(faces), gridspec_kw={"width_ratios": spans}))
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.2, top=0.88, wspace=0.15)
    palette = colormaps["tab10"]
    names = [m.name for m in tm.materials]
    for ax, (face, coords, labels, title, (polygons, material, depth)) in zip(axes, faces):
        absorbing = depth > 0
        colours = palette(material % 10)
        colours[absorbing, :3] = 0.55 * colours[absorbing, :3] + 0.45  # lighter: absorbing zone
        ax.add_collection(PolyCollection(polygons, facecolors=colours, edgecolors="0.15",
                                         linewidths=0.15))
        interface = _interface_edges(polygons, absorbing)
        if interface.size:
            ax.add_collection(LineCollection(interface, colors="red", linewidths=1.6))
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_title(title, y=1.0, pad=6)
        ax.grid(True, alpha=0.25)
    mesh = tm.skfem
    fig.suptitle(f"{tm.kind} mesh, f_max {tm.rule.f_max_hz:g} Hz: {mesh.nvertices} nodes, "
                 f"{mesh.nelements} tetrahedra; absorbing zone {tm.absorbing_thickness_m:.3g} m thick")
    handles = [Patch(facecolor=palette(i % 10), edgecolor="0.15", label=name)
               for i, name in enumerate(names)]
    handles += [Patch(facecolor=0.55 * np.array(palette(len(names) - 1)[:3]) + 0.45,
                      edgecolor="0.15", label="absorbing zone (lighter shade of its material)"),
                Line2D([], [], color="red", lw=1.6, label="study area / absorbing zone boundary")]
    fig.legend(handles=handles, loc="lower center", ncol=2, frameon=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    return path
