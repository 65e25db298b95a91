"""Tongue-palate contact (paper Sec. I A): elastic, along the wall normal, frictionless.

The palate/pharynx wall is a polyline with unit segment normals pointing into the vocal
tract (towards the tongue). For a node ``p`` let ``c`` be the closest point of the wall and
``s`` the signed distance (m): ``|p - c|``, negative when ``p`` lies on the far side of the
wall (judged with the closest segment's normal, or at an inner vertex with the normalised
mean of its two segments' normals). A penetration ``delta = -s > 0`` is answered by the
penalty force ``phi(delta) grad s`` (N) with ``grad s = (p - c) / s``: along the wall
normal, so the tangential (friction) force is exactly zero. ``phi`` is linear,
``k (delta - w/2)``, beyond a rounding depth ``w`` and ``k delta^2 / (2 w)`` below it, so
the force is continuously differentiable (a kink at first contact makes Newton's method
cycle); its potential is ``k delta^3 / (6 w)``, resp. ``k (delta^2/2 - w delta/2 + w^2/6)``.
Nodes whose closest point is an end of the polyline (below the pharynx or in front of the
incisor, where the traced wall ends) and nodes deeper than ``cutoff`` are not in contact.
"""

from __future__ import annotations

import numpy as np
from numba import njit


#: Cell size of the wall's candidate grid (m): :func:`wall_grid`.
GRID_CELL_M = 0.002
#: The grid covers the wall's bounding box grown by this much (m); outside it, a full scan.
GRID_MARGIN_M = 0.03


@njit(cache=True)
def wall_distance(px, py, seg_a, seg_b, seg_n):
    """Closest wall point ``(cx, cy)`` to ``(px, py)`` and the signed distance (m, < 0 =
    penetrated), without allocation: ``(cx, cy, signed, inside)``; ``inside`` is False when
    the closest point is an end of the wall. Scans every segment (:func:`nearest`)."""
    return nearest(px, py, seg_a, seg_b, seg_n, np.arange(seg_a.shape[0]), 0, seg_a.shape[0])


@njit(cache=True)
def nearest(px, py, seg_a, seg_b, seg_n, cand, lo, hi):
    """:func:`wall_distance` over the segments ``cand[lo:hi]`` (increasing indices) only,
    which must include the closest one (all of them, or a :func:`wall_grid` cell's list).

    Segments whose bounding box is not nearer than the best segment so far are skipped (a
    segment lies in its box, so it cannot be nearer): the result is that of the full scan,
    the first of equally near segments.
    """
    best = 1e300
    best_k = 0
    best_t = 0.0
    for e in range(lo, hi):
        k = cand[e]
        ax, ay, bx, by = seg_a[k, 0], seg_a[k, 1], seg_b[k, 0], seg_b[k, 1]
        ox = max(min(ax, bx) - px, px - max(ax, bx), 0.0)
        oy = max(min(ay, by) - py, py - max(ay, by), 0.0)
        if ox * ox + oy * oy >= best:
            continue
        d0 = bx - ax
        d1 = by - ay
        t = ((px - ax) * d0 + (py - ay) * d1) / (d0 * d0 + d1 * d1)
        t = min(max(t, 0.0), 1.0)
        dx = px - ax - t * d0
        dy = py - ay - t * d1
        dist2 = dx * dx + dy * dy
        if dist2 < best:
            best = dist2
            best_k = k
            best_t = t
    last = seg_a.shape[0] - 1
    cx = seg_a[best_k, 0] + best_t * (seg_b[best_k, 0] - seg_a[best_k, 0])
    cy = seg_a[best_k, 1] + best_t * (seg_b[best_k, 1] - seg_a[best_k, 1])
    inside = not ((best_k == 0 and best_t <= 0.0) or (best_k == last and best_t >= 1.0))
    nx, ny = seg_n[best_k, 0], seg_n[best_k, 1]
    if best_t <= 0.0 and best_k > 0:
        nx, ny = seg_n[best_k - 1, 0] + nx, seg_n[best_k - 1, 1] + ny
    elif best_t >= 1.0 and best_k < last:
        nx, ny = nx + seg_n[best_k + 1, 0], ny + seg_n[best_k + 1, 1]
    side = (px - cx) * nx + (py - cy) * ny
    dist = np.sqrt(best)
    return cx, cy, dist if side >= 0.0 else -dist, inside


def segment_distances(points: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Distances (m) from each point (P, 2) to each segment (S,): (P, S)."""
    d = seg_b - seg_a
    rel = points[:, None, :] - seg_a[None, :, :]
    t = np.clip(np.einsum("psk,sk->ps", rel, d) / np.einsum("sk,sk->s", d, d), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d[None, :, :], axis=2)


def wall_grid(seg_a: np.ndarray, seg_b: np.ndarray, seg_n: np.ndarray, cutoff: float,
              cell: float = GRID_CELL_M, margin: float = GRID_MARGIN_M):
    """Which segments can be the closest to a point of each cell of a square grid, and
    which cells no node in contact can be in.

    For a point ``p`` of a cell with centre ``c`` and half-diagonal ``r``, the closest
    segment ``k*`` satisfies ``d(c, k*) <= d(p, k*) + r <= d(p, j) + r <= d(c, j) + 2 r``
    for every segment ``j``: so the segments with ``d(c, k) <= min_j d(c, j) + 2 r`` include
    it, and :func:`nearest` over them gives the full scan's answer.

    A node in contact (penetrated, less than ``cutoff`` deep, :func:`node_contact`) lies
    behind the line of its closest segment or of a neighbour of its closest vertex (the
    vertex normal is the mean of theirs) and less than ``cutoff`` from that segment. A cell
    whose four corners are all in front of a segment's line (``(p - a) . n >= 0``) or
    which is ``cutoff`` or farther from it (``d(c, k) - r >= cutoff``), for every segment,
    holds no such node: it is marked free.

    Returns the grid's ``origin`` (2,) m, ``shape`` (2,) (cells along x, y; cell
    ``(ix, iy)`` is number ``ix * shape[1] + iy``), in compressed rows ``ptr``
    (cells + 1,) and ``seg`` (cell ``c`` lists ``seg[ptr[c]:ptr[c + 1]]``, increasing),
    and ``free`` (cells,) (1 = no contact in the cell).
    """
    lo = np.minimum(seg_a, seg_b).min(axis=0) - margin
    hi = np.maximum(seg_a, seg_b).max(axis=0) + margin
    shape = np.ceil((hi - lo) / cell).astype(np.int64)
    ix, iy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    centres = lo + cell * (np.column_stack([ix.ravel(), iy.ravel()]) + 0.5)
    dist = segment_distances(centres, seg_a, seg_b)
    r = cell / np.sqrt(2.0)
    keep = dist <= dist.min(axis=1, keepdims=True) + 2.0 * r + 1e-9
    ptr = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).astype(np.int64)
    corners = centres[:, None, :] + 0.5 * cell * np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]])
    front = np.einsum("cqk,sk->cqs", corners, seg_n) >= np.einsum("sk,sk->s", seg_a, seg_n)
    clear = front.all(axis=1) | (dist - r >= cutoff)
    return lo, shape, ptr, np.nonzero(keep)[1].astype(np.int64), clear.all(axis=1).astype(np.int64)


@njit(cache=True)
def grid_cell(kern, px, py):
    """The number of the kernel's :func:`wall_grid` cell holding ``(px, py)``; -1 outside
    the grid."""
    gx = int(np.floor((px - kern.grid_origin[0]) / kern.grid_cell))
    gy = int(np.floor((py - kern.grid_origin[1]) / kern.grid_cell))
    if 0 <= gx < kern.grid_shape[0] and 0 <= gy < kern.grid_shape[1]:
        return gx * kern.grid_shape[1] + gy
    return -1


@njit(cache=True)
def kernel_wall_distance(kern, px, py, cell):
    """:func:`wall_distance` from the kernel's wall, scanning only the segments of
    :func:`wall_grid` cell ``cell`` (:func:`grid_cell` of ``(px, py)``; all of them for -1,
    outside the grid)."""
    if cell >= 0:
        return nearest(px, py, kern.seg_a, kern.seg_b, kern.seg_n, kern.grid_seg,
                       kern.grid_ptr[cell], kern.grid_ptr[cell + 1])
    return nearest(px, py, kern.seg_a, kern.seg_b, kern.seg_n, kern.grid_all, 0,
                   kern.grid_all.size)


@njit(cache=True)
def closest_point(p, seg_a, seg_b, seg_n):
    """Closest wall point ``c`` (2,) to ``p`` (2,) and the signed distance (m, < 0 =
    penetrated): ``(c, signed, inside)``, see :func:`wall_distance`."""
    cx, cy, signed, inside = wall_distance(p[0], p[1], seg_a, seg_b, seg_n)
    return np.array([cx, cy]), signed, inside


@njit(cache=True)
def penalty(delta, stiffness, width):
    """Force magnitude (N) and potential (J) of a penetration ``delta`` (m, > 0)."""
    if delta < width:
        return stiffness * delta * delta / (2.0 * width), stiffness * delta ** 3 / (6.0 * width)
    return (stiffness * (delta - 0.5 * width),
            stiffness * (0.5 * delta * delta - 0.5 * width * delta + width * width / 6.0))


@njit(cache=True)
def node_contact(px, py, seg_a, seg_b, seg_n, stiffness, width, cutoff):
    """Penalty force ``(fx, fy)`` (N) on a node at ``(px, py)``, its potential (J) and the
    force's slope ``phi'(delta)`` (N/m) with the unit direction ``grad s`` ``(gx, gy)``:
    ``(fx, fy, potential, slope, gx, gy)``, all zero out of contact."""
    cx, cy, s, inside = wall_distance(px, py, seg_a, seg_b, seg_n)
    return contact_at(px, py, cx, cy, s, inside, stiffness, width, cutoff)


@njit(cache=True)
def kernel_contact(kern, px, py):
    """:func:`node_contact` with the kernel's wall and contact parameters: zero in a free
    cell of the :func:`wall_grid`, else from the closest point of
    :func:`kernel_wall_distance`."""
    cell = grid_cell(kern, px, py)
    if cell >= 0 and kern.grid_free[cell]:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    cx, cy, s, inside = kernel_wall_distance(kern, px, py, cell)
    return contact_at(px, py, cx, cy, s, inside, kern.k_contact, kern.contact_width,
                      kern.contact_cutoff)


@njit(cache=True)
def contact_at(px, py, cx, cy, s, inside, stiffness, width, cutoff):
    """:func:`node_contact` of a node at ``(px, py)`` whose closest wall point is
    ``(cx, cy)`` at signed distance ``s`` (:func:`wall_distance`)."""
    if inside and s < 0.0 and s > -cutoff:
        force, pot = penalty(-s, stiffness, width)
        gx, gy = (px - cx) / s, (py - cy) / s
        return force * gx, force * gy, pot, stiffness * min(-s / width, 1.0), gx, gy
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def contact_forces(x, seg_a, seg_b, seg_n, stiffness, width, cutoff, out):
    """Penalty forces (N) on nodes ``x`` (N, 2) into ``out`` (N, 2); returns the energy (J)."""
    energy = 0.0
    for i in range(x.shape[0]):
        fx, fy, pot, _, _, _ = node_contact(x[i, 0], x[i, 1], seg_a, seg_b, seg_n, stiffness,
                                            width, cutoff)
        out[i, 0] = fx
        out[i, 1] = fy
        energy += pot
    return energy
