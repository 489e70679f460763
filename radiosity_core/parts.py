"""Loose parts: the faces of each mesh grouped by connection (faces sharing a vertex position are one
part). A mesh that holds several objects (a room and the box standing in it, joined into one
Blender object) is sized and cut part by part, as if each object were a mesh of its own, so joining
meshes or separating them does not change the discretisation.

Vertices connect by position, not by index: faces given with their own copies of shared corners
(as many exporters and test scenes do) still form one surface."""
import numpy as np

WELD = 1e-9      # positions closer than this (normalised frame, scene extent 1) are one vertex


def loose_parts(V, polygons):
    """V: a mesh's vertices (normalised frame); polygons: its faces (index lists). Returns (part of
    each face (F,), per part the indices of the vertices its faces use)."""
    F = len(polygons)
    if F == 0:
        return np.zeros(0, np.int64), []
    sizes, face, vid, key = _corners(V, polygons)
    label = _components(face, key, F)
    _, part = np.unique(label, return_inverse=True)
    part = part.reshape(-1)
    # each part's vertices in one sort (not a pass over all vertices per part)
    pv = np.unique(np.column_stack([part[face], vid]), axis=0)
    bounds = np.searchsorted(pv[:, 0], np.arange(int(part.max()) + 2))
    used = [pv[bounds[k]:bounds[k + 1], 1] for k in range(int(part.max()) + 1)]
    return part, used


def _corners(V, polygons):
    """Every polygon corner: (corners per polygon, its polygon, its vertex index, its welded
    position's id: corners closer than WELD share one)."""
    sizes = np.array([len(p) for p in polygons])
    face = np.repeat(np.arange(len(polygons)), sizes)
    vid = np.concatenate([np.asarray(p, np.int64) for p in polygons])
    return sizes, face, vid, row_ids(*np.round(V[vid] / WELD).astype(np.int64).T)


def _components(face, key, nf):
    """Connected components of faces linked by shared keys: label propagation with pointer jumping
    (labels are face indices; each round every face takes the least label among its keys)."""
    label = np.arange(nf)
    nk = int(key.max()) + 1
    while True:
        lk = np.full(nk, nf)
        np.minimum.at(lk, key, label[face])
        new = label.copy()
        np.minimum.at(new, face, lk[key])
        new = new[new]
        if np.array_equal(new, label):
            return label
        label = new


def row_ids(*columns):
    """An id per row of integer columns, equal rows equal ids (np.unique(axis=0) without its
    row-wise sort: one 1-D unique per column)."""
    ids = np.zeros(len(columns[0]), np.int64)
    for c in columns:
        _, c = np.unique(np.asarray(c, np.int64), return_inverse=True)
        _, ids = np.unique(ids * (int(c.max()) + 1 if c.size else 1) + c.reshape(-1), return_inverse=True)
        ids = ids.reshape(-1)
    return ids


def closed_parts(V, polygons, part):
    """Per loose part: is it a closed surface with one orientation (every edge, by vertex position,
    used once in each direction)? A point inside such a part sees only the back of its faces."""
    n = int(part.max()) + 1 if len(part) else 0
    if not n:
        return np.zeros(0, bool)
    sizes, face, vid, key = _corners(V, polygons)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    i = np.arange(len(key)) + 1
    nxt = key[np.where(i < start + np.repeat(sizes, sizes), i, start)]     # each corner's next one
    K = int(key.max()) + 1
    directed = key * K + nxt
    reverse = nxt * K + key
    ok = key != nxt
    uniq, count = np.unique(directed[ok], return_counts=True)
    once = np.ones(n, bool)
    np.logical_and.at(once, part[face[ok]], count[np.searchsorted(uniq, directed[ok])] == 1)
    pos = np.searchsorted(uniq, reverse[ok])
    has_reverse = (pos < len(uniq)) & (uniq[np.minimum(pos, len(uniq) - 1)] == reverse[ok])
    np.logical_and.at(once, part[face[ok]], has_reverse)
    return once
