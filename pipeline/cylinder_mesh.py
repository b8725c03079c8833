"""Meshes for display: truncated cones along the skeleton edges (the paper's cylinder
model), the skeleton cut at the pruning points (the tree after pruning), and the
alpha-shape surface of a cloud. Arrays in, arrays out; no files.
"""

from __future__ import annotations

import numpy as np

from pipeline.cylinder_mesh_config import MeshConfig  # re-exported: the light config module
from pipeline.skeleton_analysis import TreeStructure
from pipeline.space_colonization import Skeleton, validate_cloud
from pipeline.voxel_thinning import thin_to_voxels


def _frames(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to each row of `axis` (unit rows)."""
    helper = np.where(np.abs(axis[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(axis, u)


def cone_mesh(skeleton: Skeleton, radii: np.ndarray,
              config: MeshConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One open truncated cone per edge, radius radii[parent] at the parent end and
    radii[child] at the child end: vertices (2*S*E, 3), triangles (2*S*E, 3) int."""
    cfg = config or MeshConfig()
    r = np.asarray(radii, dtype=float)
    if r.shape != (skeleton.size,):
        raise ValueError(f"radii must have one value per node ({skeleton.size})")
    child = np.flatnonzero(skeleton.parent >= 0)
    child = child[np.linalg.norm(skeleton.nodes[child]
                                 - skeleton.nodes[skeleton.parent[child]], axis=1) > 1e-9]
    if len(child) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    par = skeleton.parent[child]
    a, b = skeleton.nodes[par], skeleton.nodes[child]
    axis = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    u, v = _frames(axis)
    s = cfg.sides
    phi = np.linspace(0.0, 2 * np.pi, s, endpoint=False)
    ring = np.cos(phi)[None, :, None] * u[:, None] + np.sin(phi)[None, :, None] * v[:, None]
    bottom = a[:, None] + r[par][:, None, None] * ring  # (E, S, 3)
    top = b[:, None] + r[child][:, None, None] * ring
    vertices = np.concatenate([bottom, top], axis=1).reshape(-1, 3)
    e = np.arange(len(child))[:, None] * 2 * s
    i = np.arange(s)[None, :]
    j = (i + 1) % s
    lo_i, lo_j, hi_i, hi_j = e + i, e + j, e + s + i, e + s + j
    tris = np.stack([np.stack([lo_i, lo_j, hi_j], -1), np.stack([lo_i, hi_j, hi_i], -1)],
                    axis=2).reshape(-1, 3)
    return vertices, tris.astype(np.int64)


def _cut(skeleton: Skeleton, structure: TreeStructure,
         radii: np.ndarray | None) -> tuple[Skeleton, np.ndarray | None]:
    if len(structure.labels) != skeleton.size:
        raise ValueError("the structure was not made from this skeleton")
    children = skeleton.children()
    removed = np.zeros(skeleton.size, dtype=bool)
    cut_nodes, cut_parent, cut_radius = [], [], []
    for pp in structure.pruning_points:
        a, b = pp.edge
        stack = [b]
        while stack:  # the child end of the cut edge and everything below it go
            v = stack.pop()
            removed[v] = True
            stack.extend(int(k) for k in children[v])
        cut_nodes.append(pp.position)
        cut_parent.append(a)
        if radii is not None:
            cut_radius.append(radii[a] + pp.edge_fraction * (radii[b] - radii[a]))
    keep = np.flatnonzero(~removed)
    new_index = np.full(skeleton.size, -1, dtype=np.int64)
    new_index[keep] = np.arange(len(keep))
    old_parent = skeleton.parent[keep]
    parent = np.where(old_parent >= 0, new_index[np.maximum(old_parent, 0)], -1)
    nodes = skeleton.nodes[keep]
    if cut_nodes:
        nodes = np.vstack([nodes, np.asarray(cut_nodes)])
        parent = np.concatenate([parent, new_index[np.asarray(cut_parent)]])
    out_radii = None
    if radii is not None:
        out_radii = np.concatenate([np.asarray(radii, dtype=float)[keep],
                                    np.asarray(cut_radius, dtype=float)])
    return Skeleton(nodes, parent), out_radii


def prune_skeleton(skeleton: Skeleton, structure: TreeStructure) -> Skeleton:
    """The skeleton after the cuts: at each pruning point the cut edge ends there (a new
    node) and everything downstream of the point is removed. Nodes keep their order."""
    return _cut(skeleton, structure, None)[0]


def prune_with_radii(skeleton: Skeleton, structure: TreeStructure,
                     radii: np.ndarray) -> tuple[Skeleton, np.ndarray]:
    """prune_skeleton plus the radii of the kept nodes (a cut node gets the radius
    interpolated on its edge): the pruned model keeps the tree's real thickness."""
    r = np.asarray(radii, dtype=float)
    if r.shape != (skeleton.size,):
        raise ValueError(f"radii must have one value per node ({skeleton.size})")
    pruned, out = _cut(skeleton, structure, r)
    assert out is not None
    return pruned, out


def alpha_shape_mesh(points: np.ndarray,
                     config: MeshConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Alpha-shape surface of a cloud after a voxel thinning and a point cap: vertices
    (V, 3), triangles (T, 3) wound outwards. The Delaunay tetrahedra whose circumsphere
    is smaller than `alpha` are kept and their boundary faces (faces of exactly one kept
    tetrahedron) returned. scipy's Qhull, not Open3D: same surface, no 0.4 s import.
    Fewer than 4 points (or all coplanar) give empty arrays."""
    cfg = config or MeshConfig()
    pts = validate_cloud(points)
    if cfg.alpha_voxel > 0:
        pts = thin_to_voxels(pts, None, cfg.alpha_voxel).points
    if len(pts) > cfg.alpha_max_points:
        pts = pts[:: int(np.ceil(len(pts) / cfg.alpha_max_points))]
    empty = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    if len(pts) < 4:
        return empty
    from scipy.spatial import Delaunay, QhullError

    try:
        tets = Delaunay(pts).simplices
    except (QhullError, ValueError):  # coplanar or otherwise degenerate
        return empty
    kept = tets[_circumradii(pts[tets]) < cfg.alpha]
    if len(kept) == 0:
        return empty
    # Face i of a tetrahedron leaves out vertex i, which lies inside that face.
    leave_out = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    faces = np.concatenate([kept[:, list(f)] for f in leave_out])
    inner = np.concatenate([kept[:, i] for i in range(4)])
    first, counts = _unique_faces(np.sort(faces, axis=1), len(pts))
    boundary = first[counts == 1]
    faces, inner = faces[boundary], inner[boundary]
    a, b, c = pts[faces[:, 0]], pts[faces[:, 1]], pts[faces[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), pts[inner] - a) > 0
    faces[inward] = faces[inward][:, [0, 2, 1]]
    used, remap = np.unique(faces, return_inverse=True)
    return pts[used].copy(), remap.reshape(faces.shape).astype(np.int64)


def _unique_faces(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(faces, axis=0, return_index=True, return_counts=True)'s index and counts
    for (F, 3) sorted vertex triples below `n`: each triple as one int64 key (i n + j) n + k,
    which orders as the rows do, so the first indices come in the same order (a stable
    sort either way). Row-wise unique sorts a structured view: ~20 ms against ~1 ms on a
    tree's 20 k faces."""
    if n**3 >= 2**63:  # the key would overflow: the row-wise unique
        _, first, counts = np.unique(faces, axis=0, return_index=True, return_counts=True)
        return first, counts
    f = faces.astype(np.int64)
    key = (f[:, 0] * n + f[:, 1]) * n + f[:, 2]
    _, first, counts = np.unique(key, return_index=True, return_counts=True)
    return first, counts


def _circumradii(tet: np.ndarray) -> np.ndarray:
    """Circumsphere radius of each (T, 4, 3) tetrahedron; inf for flat ones."""
    edges = tet[:, 1:] - tet[:, :1]  # (T, 3, 3)
    rhs = 0.5 * np.einsum("tij,tij->ti", edges, edges)
    det = np.linalg.det(edges)
    ok = np.abs(det) > 1e-15
    radii = np.full(len(tet), np.inf)
    if np.any(ok):
        centre = np.linalg.solve(edges[ok], rhs[ok][..., None])[..., 0]
        radii[ok] = np.linalg.norm(centre, axis=1)
    return radii
