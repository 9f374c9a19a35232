"""No-fly zones: validation, free-space geometry and exact obstacle-aware catch times.

Zones are polygons (any simple polygon, convex or not) the vehicles may touch but never
enter; targets may cross them. With `planner.obstacle_margin`, every zone is first grown
by that margin with a mitred (polygonal) buffer, so the vehicles keep the margin and the
zones keep few corners. Touching or overlapping zones are merged (shapely unary_union)
into the blocked region U; the free space is the complement of U's interior.

Shortest free paths
-------------------
The shortest path between two free points is a polyline that turns only at convex
corners of U (a convex corner of the obstacle is a reflex corner of the free space).
C is that set of corners; G[a, b] is the all-pairs shortest free distance between corners
(Floyd-Warshall over the visibility graph of C). From a point p,

    dist(p, c) = min over corners a visible from p of |p a| + G[a, c],
    D(p, x)    = |p x| if x is visible from p, else min over corners c visible from x
                 of dist(p, c) + |c x|.

Earliest catch with zones (exact)
---------------------------------
A vehicle of speed s at p at time t, chasing target q(t') = q0 + v t' with |v| < s, can be
at x at time t' iff D(p, x) <= s (t' - t) (it may loiter). The catch time is
T* = inf R, R = {t' >= t : D(p, q(t')) <= s (t' - t)}. Split R by the last corner c of the
path (c = p for the direct segment, dist(p, p) = 0):

    R = union over c of  {t' : f_c(t') <= 0}  intersected with  V_c,
    f_c(t') = dist(p, c) + |c q(t')| - s (t' - t),   V_c = {t' : c sees q(t')}.

f_c is strictly decreasing (|d/dt' |c q(t')|| <= |v| < s), so {f_c <= 0} = [T_c, inf) where
T_c is the closed-form straight catch from c leaving at t + dist(p, c)/s
(mtsp_mav.core.intercept.catch_time). Hence T* = min over c of T*_c, T*_c = inf([T_c, inf) & V_c).
Two facts make this cheap and exact:

1. T_c >= T_p for every c (triangle inequality), so when the direct straight catch is
   unobstructed (segment p q(T_p) free) it is the answer: the common case costs one
   segment test. Likewise any c valid at its own T_c gives an upper bound `best`, and
   candidates with T_c >= best are dropped.
2. For a candidate invalid at T_c, whether the segment c q(t') meets U changes only at
   finitely many event times: q(t') collinear with c and a vertex of U (the segment sweeps
   over a vertex: section III's "substitute the vertices into the line equation"), or q(t')
   on an edge of U (the target enters or leaves a zone; a target inside a zone is never
   visible). Between consecutive events the status is constant, so testing one interior
   point of each interval and taking the left end of the first free interval gives T*_c
   exactly; after the last event the status is constant for ever, so "never" is exact
   too. The planning horizon (planner.horizon, see `default_horizon`) then turns catches
   after it into np.inf ("unreachable").

Floating point: blocking is tested against U shrunk by EPS_PLAN (1e-7 m) so that paths along
zone edges and through corners count as touching, not entering; path reconstruction uses
U shrunk by EPS_PATH. Event times are computed on U itself (its vertices and edges), so an
event answer puts the target exactly on U's boundary and the last leg exactly through a
corner of U, EPS_PLAN clear of the shrunk zones (the status change against the shrunk
zones lies within EPS_PLAN / speed seconds before it: the answer is exact to ~1e-8 s). A
planned path may graze a zone by at most ~3e-7 m; `path_violations` checks paths with a
1e-6 m tolerance.

Everything is vectorised over numpy arrays of any broadcastable shape (the exact DP calls
catch with (masks, n) arrays); corner distances of a fixed point (starts, homes) are cached.

Earliest catch is best (FIFO) with zones whenever targets stay outside the (margin-grown)
zones between catches, because the vehicle can then shadow the target; a target that crosses
a zone may be better caught later on its far side. The model stays earliest-catch; where FIFO
may fail the planners account for it (`inside_intervals` here, the rest in mtsp_mav.core.fifo).
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import replace
from typing import Any, Iterable, Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import unary_union

from .errors import ScenarioError
from .intercept import catch_time
from .timing import ClosedForm

Array = NDArray[np.float64]

EPS_PLAN = 1e-7        # metres: blocking tests use U shrunk by this (touching is allowed)
EPS_PATH = 3e-7        # metres: path reconstruction uses U shrunk by this (a little looser)
PATH_TOL = 1e-6        # metres: tolerance of path_violations
MITRE_LIMIT = 2.0      # margin buffer: mitred corners, bevelled beyond 2 x margin
_CHUNK = 1 << 21       # elements per vectorised block


class UnreachableError(ScenarioError):
    """A target no vehicle can catch within the planning horizon, or a home no path reaches."""


# ----------------------------------------------------------------------------------------------
# validation


def _ring_points(points: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    pts = [(float(x), float(y)) for x, y in points]
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts = pts[:-1]
    return pts


def zone_polygon(index: int, obstacle: Any) -> Polygon:
    """The obstacle's polygon, or ValueError('obstacles[i].polygon: ...') naming it."""
    pts = _ring_points(obstacle.polygon)
    distinct = len(set(pts))
    where = f"obstacles[{index}].polygon"
    if distinct < 3:
        raise ValueError(f"{where}: obstacle {obstacle.id} has {distinct} distinct corners, needs at least 3")
    poly = Polygon(pts)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise ValueError(f"{where}: obstacle {obstacle.id} is not a simple polygon ({reason}); "
                         "its edges must not cross or touch")
    if not poly.area > 0:
        raise ValueError(f"{where}: obstacle {obstacle.id} has zero area")
    return poly


def grow(poly: Polygon, margin: float) -> Polygon:
    """The zone grown by the margin, mitred so that corners stay few (contains the round buffer)."""
    if margin <= 0:
        return orient(poly, 1.0)
    out = poly.buffer(margin, join_style="mitre", mitre_limit=MITRE_LIMIT)
    return orient(out, 1.0)


def validate_obstacles(obstacles: Sequence[Any], vehicles: Sequence[Any], margin: float) -> None:
    """Raise ValueError('obstacles[i].polygon: ...') for a bad polygon or a start/home inside a zone.

    Overlapping or touching zones are fine (they are merged); a vehicle's start or home in the
    interior of the merged, margin-grown zones is an error naming the obstacle and the vehicle.
    """
    polys = [zone_polygon(i, o) for i, o in enumerate(obstacles)]
    if not polys:
        return
    grown = [grow(p, margin) for p in polys]
    union = unary_union(grown)
    for v in vehicles:
        for what, pt in (("start", v.start), ("home", v.home_point)):
            point = Point(pt)
            if not union.contains(point):     # boundary is allowed; contains() is interior-only
                continue
            i = next((i for i, g in enumerate(grown) if g.intersects(point)), 0)
            extra = f" or within its {margin:g} m margin" if margin > 0 else ""
            raise ValueError(f"obstacles[{i}].polygon: vehicle {v.id}'s {what} ({pt[0]:g}, {pt[1]:g}) is inside "
                             f"no-fly zone {obstacles[i].id}{extra}")


# ----------------------------------------------------------------------------------------------
# vectorised geometry


def _polygons(geom: Any) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def _rings(geom: Any) -> list[NDArray[np.float64]]:
    """Every ring (exterior and holes) of the oriented polygons, as open (m, 2) coordinate arrays."""
    out = []
    for poly in _polygons(geom):
        poly = orient(poly, 1.0)
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords, dtype=np.float64)[:-1]
            if len(xy) >= 3:
                out.append(xy)
    return out


def _edges(geom: Any) -> NDArray[np.float64]:
    rings = _rings(geom)
    if not rings:
        return np.zeros((0, 4))
    return np.concatenate([np.hstack([r, np.roll(r, -1, axis=0)]) for r in rings])


def _convex_corners(geom: Any) -> NDArray[np.float64]:
    """Corners where the obstacle's interior angle is below 180 degrees (the free space turns there).

    Returns (N, 6): corner x, y, then its previous and next ring neighbours (for tangency tests).
    """
    out = []
    for r in _rings(geom):      # oriented: interior on the left of every ring
        prev, nxt = np.roll(r, 1, axis=0), np.roll(r, -1, axis=0)
        e1, e2 = r - prev, nxt - r
        cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        scale = np.hypot(*e1.T) * np.hypot(*e2.T)
        keep = cross > 1e-12 * scale
        out.append(np.hstack([r, prev, nxt])[keep])
    return np.concatenate(out) if out else np.zeros((0, 6))


class EdgeSet:
    """Edges of a polygonal region grouped by connected part, each with its bounding box."""

    def __init__(self, geom: Any):
        self.groups = [(e, e[:, [0, 2]].min(), e[:, [0, 2]].max(), e[:, [1, 3]].min(), e[:, [1, 3]].max())
                       for e in (_edges(p) for p in _polygons(geom)) if len(e)]
        self.all = np.concatenate([g[0] for g in self.groups]) if self.groups else np.zeros((0, 4))


def segments_blocked(edges: EdgeSet | NDArray[np.float64], ax: ArrayLike, ay: ArrayLike, bx: ArrayLike,
                     by: ArrayLike) -> NDArray[np.bool_]:
    """Whether each closed segment a-b meets any closed edge (vectorised, any broadcast shape).

    With the edges of a region R and one endpoint of each segment outside R, this is exactly
    "the segment meets R". Parts of R whose bounding box the segment misses are skipped.
    """
    if not isinstance(edges, EdgeSet):
        es = EdgeSet.__new__(EdgeSet)
        e = np.asarray(edges, dtype=np.float64).reshape(-1, 4)
        es.groups = [(e, e[:, [0, 2]].min(), e[:, [0, 2]].max(), e[:, [1, 3]].min(), e[:, [1, 3]].max())] if len(e) else []
        edges = es
    ax, ay, bx, by = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (ax, ay, bx, by)))
    shape = ax.shape
    ax, ay, bx, by = (a.ravel() for a in (ax, ay, bx, by))
    out = np.zeros(ax.size, dtype=bool)
    if ax.size == 0:
        return out.reshape(shape)
    sxlo, sxhi = np.minimum(ax, bx), np.maximum(ax, bx)
    sylo, syhi = np.minimum(ay, by), np.maximum(ay, by)
    for e, xlo, xhi, ylo, yhi in edges.groups:
        rows = np.flatnonzero(~out & (sxlo <= xhi) & (sxhi >= xlo) & (sylo <= yhi) & (syhi >= ylo))
        if rows.size == 0:
            continue
        cx, cy, dx, dy = (e[:, i][None, :] for i in range(4))
        ex, ey = dx - cx, dy - cy
        step = max(1, _CHUNK // len(e))
        for lo in range(0, rows.size, step):
            r = rows[lo:lo + step]
            sax, say, sbx, sby = ax[r, None], ay[r, None], bx[r, None], by[r, None]
            d1 = ex * (say - cy) - ey * (sax - cx)
            d2 = ex * (sby - cy) - ey * (sbx - cx)
            hit = d1 * d2 <= 0
            sx, sy = sbx - sax, sby - say
            d3 = sx * (cy - say) - sy * (cx - sax)
            d4 = sx * (dy - say) - sy * (dx - sax)
            hit &= d3 * d4 <= 0
            # collinear pieces only meet if their extents overlap
            col = (d1 == 0) & (d2 == 0)
            if col.any():
                over = ((np.minimum(sax, sbx) <= np.maximum(cx, dx)) & (np.maximum(sax, sbx) >= np.minimum(cx, dx))
                        & (np.minimum(say, sby) <= np.maximum(cy, dy)) & (np.maximum(say, sby) >= np.minimum(cy, dy)))
                hit &= ~col | over
            out[r] = hit.any(axis=1)
    return out.reshape(shape)


# ----------------------------------------------------------------------------------------------
# free space


class FreeSpace:
    """The merged zones with their visibility graph; plugs into Problem.catch/go_home/corners."""

    def __init__(self, polygons: Sequence[Polygon], ids: Sequence[str], margin: float = 0.0,
                 horizon_s: float = math.inf):
        self.ids = tuple(ids)
        self.margin = float(margin)
        self.zones = tuple(orient(p, 1.0) for p in polygons)
        self.grown = tuple(grow(p, margin) for p in self.zones)
        self.union = unary_union(self.grown)
        self.horizon_s = float(horizon_s)
        core = self.union.buffer(-EPS_PLAN, join_style="mitre")
        core_path = self.union.buffer(-EPS_PATH, join_style="mitre")
        self._edges = EdgeSet(core)
        self._path_edges = EdgeSet(core_path)
        # event geometry is the zones' own boundary (not the shrunk one), so that event times put the
        # target on the zone boundary and the segment through zone corners, clear of the shrunk zones
        self._uedges = _edges(self.union)
        self._verts = self._uedges[:, :2].copy()
        corners = _convex_corners(self.union)
        self.corners_xy = corners[:, :2].copy()
        self._nbr = corners[:, 2:]
        self._graph()
        self._point_cache: OrderedDict[tuple[float, float], Array] = OrderedDict()
        self._home_cache: dict[tuple[float, float], Array] = {}
        self._target_events: dict[tuple[float, ...], Array] = {}
        self.calls = 0     # catch evaluations (points), for the benchmark

    # -- graph ----------------------------------------------------------------------------
    def _graph(self) -> None:
        C = self.corners_xy
        n = len(C)
        d = np.hypot(C[:, None, 0] - C[None, :, 0], C[:, None, 1] - C[None, :, 1])
        blk = self.blocked(C[:, None, 0], C[:, None, 1], C[None, :, 0], C[None, :, 1])
        G = np.where(blk, np.inf, d)
        np.fill_diagonal(G, 0.0)
        nxt = np.where(np.isfinite(G), np.arange(n)[None, :], -1)
        for m in range(n):
            via = G[:, m:m + 1] + G[m:m + 1, :]
            better = via < G
            G = np.where(better, via, G)
            nxt = np.where(better, nxt[:, m:m + 1], nxt)
        self.G = G
        self._next = nxt

    def blocked(self, ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike) -> NDArray[np.bool_]:
        """Whether segment a-b enters the zones (planning tolerance), vectorised."""
        return segments_blocked(self._edges, ax, ay, bx, by)

    def _blocked_path(self, ax, ay, bx, by) -> NDArray[np.bool_]:
        return segments_blocked(self._path_edges, ax, ay, bx, by)

    def inside(self, x: float, y: float) -> bool:
        """Whether a point is in the interior of the (merged, grown) zones."""
        return bool(self.union.contains(Point(x, y)))

    # -- distances ------------------------------------------------------------------------
    def tangent(self, c: NDArray[np.int64], x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
        """Whether the line from point x to corner c leaves both of c's edges on one side.

        A shortest path only turns at a corner where it is tangent to the zone (otherwise the turn
        can be cut on the free side), so first and last legs to non-tangent corners are skipped.
        A point on the line of one of c's edges (a target caught as it leaves a zone) counts as
        tangent whatever the rounding: keeping a corner is always safe, dropping it is not.
        """
        C, nb = self.corners_xy[c], self._nbr[c]
        ux, uy = C[..., 0] - x, C[..., 1] - y
        e1x, e1y = nb[..., 0] - C[..., 0], nb[..., 1] - C[..., 1]
        e2x, e2y = nb[..., 2] - C[..., 0], nb[..., 3] - C[..., 1]
        o1 = ux * e1y - uy * e1x
        o2 = ux * e2y - uy * e2x
        u = np.hypot(ux, uy)
        flat = (np.abs(o1) <= 1e-9 * u * np.hypot(e1x, e1y)) | (np.abs(o2) <= 1e-9 * u * np.hypot(e2x, e2y))
        return (o1 * o2 >= 0) | flat

    def _sees(self, c: NDArray[np.int64], x: ArrayLike, y: ArrayLike, path: bool = False) -> NDArray[np.bool_]:
        """Whether corner c is tangent from, and sees, point x (vectorised; tangency tested first)."""
        c, x, y = np.broadcast_arrays(np.asarray(c), np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        ok = self.tangent(c, x, y)
        idx = np.flatnonzero(ok)
        if idx.size:
            cf, xf, yf = c.ravel()[idx], x.ravel()[idx], y.ravel()[idx]
            f = self._blocked_path if path else self.blocked
            okf = ok.ravel()
            okf[idx] = ~f(self.corners_xy[cf, 0], self.corners_xy[cf, 1], xf, yf)
            ok = okf.reshape(c.shape)
        return ok

    def _first_leg(self, px: Array, py: Array, path: bool = False) -> Array:
        """(M, N) straight distance from each point to each corner it sees tangentially, else inf."""
        C = self.corners_xy
        N = len(C)
        vis = self._sees(np.arange(N)[None, :], px[:, None], py[:, None], path)
        return np.where(vis, np.hypot(C[None, :, 0] - px[:, None], C[None, :, 1] - py[:, None]), np.inf)

    def corner_distances(self, px: Array, py: Array) -> Array:
        """(M, N) shortest free distance from each point to each corner."""
        N = len(self.corners_xy)
        if len(px) == 1:
            key = (float(px[0]), float(py[0]))
            hit = self._point_cache.get(key)
            if hit is not None:
                self._point_cache.move_to_end(key)
                return hit[None, :]
        first = self._first_leg(px, py)
        out = np.empty((len(px), N))
        step = max(1, _CHUNK // max(1, N * N))
        for lo in range(0, len(px), step):
            out[lo:lo + step] = np.min(first[lo:lo + step, :, None] + self.G[None, :, :], axis=1)
        if len(px) == 1:
            self._point_cache[key] = out[0]
            if len(self._point_cache) > 4096:
                self._point_cache.popitem(last=False)
        return out

    def _to_point(self, hx: float, hy: float) -> Array:
        """(N,) shortest free distance from each corner to the fixed point h (cached)."""
        key = (hx, hy)
        if key not in self._home_cache:
            C = self.corners_xy
            vis = self._sees(np.arange(len(C)), hx, hy)
            last = np.where(vis, np.hypot(C[:, 0] - hx, C[:, 1] - hy), np.inf)
            self._home_cache[key] = np.min(self.G + last[None, :], axis=1) if len(C) else last
        return self._home_cache[key]

    def distance_to_point(self, px: ArrayLike, py: ArrayLike, hx: float, hy: float) -> Array:
        """Shortest free distance from points p to the fixed point h (vectorised)."""
        px, py = np.broadcast_arrays(np.asarray(px, dtype=np.float64), np.asarray(py, dtype=np.float64))
        shape = px.shape
        px, py = px.ravel(), py.ravel()
        out = np.hypot(hx - px, hy - py)
        blk = self.blocked(px, py, hx, hy)
        rows = np.flatnonzero(blk)
        if rows.size:
            if len(self.corners_xy) == 0:
                out[rows] = np.inf
            else:
                dh = self._to_point(float(hx), float(hy))
                first = self._first_leg(px[rows], py[rows])
                out[rows] = np.min(first + dh[None, :], axis=1)
        return out.reshape(shape)

    def shortest_path(self, p: Sequence[float], q: Sequence[float]) -> list[tuple[float, float]] | None:
        """Corners the shortest free path from p to q turns at ([] if straight, None if none exists)."""
        px, py = float(p[0]), float(p[1])
        qx, qy = float(q[0]), float(q[1])
        if not self._blocked_path(px, py, qx, qy):
            return []
        C = self.corners_xy
        if len(C) == 0:
            return None
        a = self._first_leg(np.array([px]), np.array([py]), path=True)[0]
        vis = self._sees(np.arange(len(C)), qx, qy, path=True)
        b = np.where(vis, np.hypot(C[:, 0] - qx, C[:, 1] - qy), np.inf)
        tot = a[:, None] + self.G + b[None, :]
        i, j = np.unravel_index(int(np.argmin(tot)), tot.shape)
        if not np.isfinite(tot[i, j]):
            return None
        seq = [int(i)]
        while seq[-1] != j:
            seq.append(int(self._next[seq[-1], j]))
        return [(float(C[c, 0]), float(C[c, 1])) for c in seq]

    # -- timing (the Problem hooks) -------------------------------------------------------
    def catch(self, problem: Any, k: int, j: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Earliest obstacle-aware catch of target j by vehicle k from p at time t (absolute; inf if none)."""
        px, py, t = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (px, py, t)))
        shape = px.shape
        px, py, t = px.ravel(), py.ravel(), t.ravel()
        self.calls += px.size
        s = float(problem.speed[k])
        q0x, q0y = (float(c) for c in problem.tpos[j])
        vx, vy = (float(c) for c in problem.tvel[j])
        good = np.isfinite(px) & np.isfinite(py) & np.isfinite(t)
        out = np.full(px.size, np.inf)
        with np.errstate(invalid="ignore"):
            T0 = catch_time(np.where(good, px, 0), np.where(good, py, 0), np.where(good, t, 0), q0x, q0y, vx, vy, s)
        blk = self.blocked(px, py, q0x + vx * T0, q0y + vy * T0)
        free = good & ~blk
        out[free] = T0[free]
        rows = np.flatnonzero(good & blk)
        if rows.size:
            out[rows] = self._catch_blocked(s, (q0x, q0y, vx, vy), px[rows], py[rows], t[rows], T0[rows])
        out[out > self.horizon_s] = np.inf
        return out.reshape(shape)

    def _catch_blocked(self, s: float, tgt: tuple[float, float, float, float], px: Array, py: Array,
                       t: Array, T0: Array) -> Array:
        q0x, q0y, vx, vy = tgt
        M = px.size
        C = self.corners_xy
        N = len(C)
        best = np.full(M, np.inf)
        if N:
            dist = self.corner_distances(px, py)                       # (M, N)
            fin = np.isfinite(dist)
            leave = np.where(fin, t[:, None] + dist / s, 0.0)
            Tc = catch_time(C[None, :, 0], C[None, :, 1], leave, q0x, q0y, vx, vy, s)
            Tc = np.where(fin & (Tc <= self.horizon_s), Tc, np.inf)
            r, c = np.nonzero(np.isfinite(Tc))
            tc = Tc[r, c]
            ok = self._sees(c, q0x + vx * tc, q0y + vy * tc)
            np.minimum.at(best, r[ok], tc[ok])
            hi = np.minimum(best, self.horizon_s)
            hard = ~ok & (tc < hi[r])
            hr, hc = r[hard], c[hard]
            sx = np.concatenate([px, C[hc, 0]])
            sy = np.concatenate([py, C[hc, 1]])
            lo = np.concatenate([T0, tc[hard]])
            rows = np.concatenate([np.arange(M), hr])
            cid = np.concatenate([np.full(M, -1), hc])
        else:
            sx, sy, lo, rows, cid = px, py, T0, np.arange(M), np.full(M, -1)
        hi = np.minimum(best, self.horizon_s)[rows]
        keep = lo < hi
        if keep.any():
            found = self._first_visible(sx[keep], sy[keep], lo[keep], hi[keep], tgt, cid[keep])
            np.minimum.at(best, rows[keep], found)
        return best

    def _events_of_target(self, tgt: tuple[float, float, float, float]) -> Array:
        """Times the target crosses an edge of the zones (it enters or leaves one)."""
        ev = self._target_events.get(tgt)
        if ev is None:
            q0x, q0y, vx, vy = tgt
            E = self._uedges
            ex, ey = E[:, 2] - E[:, 0], E[:, 3] - E[:, 1]
            den = ex * vy - ey * vx
            with np.errstate(divide="ignore", invalid="ignore"):
                tt = -(ex * (q0y - E[:, 1]) - ey * (q0x - E[:, 0])) / den
                u = ((q0x + vx * tt - E[:, 0]) * ex + (q0y + vy * tt - E[:, 1]) * ey) / (ex * ex + ey * ey)
            ev = tt[(den != 0) & (u >= -1e-9) & (u <= 1 + 1e-9) & np.isfinite(tt)]
            self._target_events[tgt] = ev
        return ev

    def inside_intervals(self, tgt: tuple[float, float, float, float]) -> Array:
        """(m, 2) open time intervals in which the target is strictly inside the zones, in time order.

        Between consecutive boundary crossings (`_events_of_target`) the target is either inside
        or not throughout, so one interior point per interval decides (shapely's interior test).
        Intervals are not merged across a crossing that only touches the boundary, so the free
        sojourns (the complement) may include single instants. A static target has none (one
        inside the zones is refused when the scenario is loaded). `fifo.py` uses these.
        """
        q0x, q0y, vx, vy = tgt
        ev = np.unique(self._events_of_target(tgt))
        cuts = np.concatenate([[-np.inf], ev, [np.inf]])
        lo, hi = cuts[:-1], cuts[1:]
        with np.errstate(invalid="ignore"):
            mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                           np.where(np.isfinite(hi), hi - 1.0, np.where(np.isfinite(lo), lo + 1.0, 0.0)))
        inside = shapely.contains_xy(self.union, q0x + vx * mid, q0y + vy * mid)
        return np.stack([lo[inside], hi[inside]], axis=1)

    def _first_visible(self, sx: Array, sy: Array, lo: Array, hi: Array,
                       tgt: tuple[float, float, float, float], cid: NDArray[np.int64]) -> Array:
        """For each source: first t' in [lo, hi) at which it sees the target (inf if none).

        Sources are corners (cid >= 0: they must also be tangent from the target) or the
        vehicle's own point (cid = -1: direct segment).
        """
        q0x, q0y, vx, vy = tgt
        W = self._verts
        te = self._events_of_target(tgt)
        out = np.full(sx.size, np.inf)
        width = len(W) + len(te) + 1
        step = max(1, _CHUNK // (4 * width))
        for a in range(0, sx.size, step):
            sl = slice(a, a + step)
            cx, cy, l, h = sx[sl, None], sy[sl, None], lo[sl, None], hi[sl, None]
            wx, wy = W[None, :, 0] - cx, W[None, :, 1] - cy
            den = wx * vy - wy * vx
            with np.errstate(divide="ignore", invalid="ignore"):
                tv = -(wx * (q0y - cy) - wy * (q0x - cx)) / den
            ev = np.concatenate([tv, np.broadcast_to(te[None, :], (len(cx), len(te)))], axis=1)
            ev = np.where((ev > l) & (ev < h), ev, np.inf)
            B = np.sort(np.concatenate([l, ev], axis=1), axis=1)        # lo, events..., inf padding
            right = np.concatenate([B[:, 1:], np.full((len(B), 1), np.inf)], axis=1)
            right = np.where(np.isfinite(right), right, h)              # the last interval ends at hi
            live = np.isfinite(B)
            mid = np.where(np.isfinite(right), 0.5 * (B + right), B + 1.0)
            r, k = np.nonzero(live)
            tm = mid[r, k]
            qx, qy = q0x + vx * tm, q0y + vy * tm
            cr = cid[sl][r]
            vis = np.empty(r.size, dtype=bool)
            d = cr < 0
            vis[d] = ~self.blocked(sx[sl][r[d]], sy[sl][r[d]], qx[d], qy[d])
            vis[~d] = self._sees(cr[~d], qx[~d], qy[~d])
            first = np.full(len(B), np.inf)
            np.minimum.at(first, r[vis], B[r[vis], k[vis]])
            out[sl] = first
        return out

    # targets keep their constant velocity: zones change only the vehicles' paths (timing.Timing)
    positions = staticmethod(ClosedForm.positions)

    def target_at(self, problem: Any, j: int, t: ArrayLike) -> tuple[Array, Array]:
        return ClosedForm.positions(problem, j, t)

    def go_home(self, problem: Any, k: int, px: ArrayLike, py: ArrayLike, t: ArrayLike) -> Array:
        """Time vehicle k, at p at time t, reaches its home along the shortest free path."""
        hx, hy = (float(c) for c in problem.home[k])
        px, py, t = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (px, py, t)))
        good = np.isfinite(px) & np.isfinite(py) & np.isfinite(t)
        d = self.distance_to_point(np.where(good, px, hx), np.where(good, py, hy), hx, hy)
        return np.where(good, t + d / float(problem.speed[k]), np.inf)

    def corners(self, problem: Any, k: int, p: Sequence[float], t0: float, q: Sequence[float],
                t1: float) -> list[tuple[float, float, float]]:
        """Corners (east, north, time) the shortest free path from p (at t0) to q turns at, at speed s."""
        path = self.shortest_path(p, q)
        if not path:
            return []
        s = float(problem.speed[k])
        out = []
        x, y, t = float(p[0]), float(p[1]), float(t0)
        for cx, cy in path:
            t += math.hypot(cx - x, cy - y) / s
            out.append((cx, cy, min(t, float(t1))))
            x, y = cx, cy
        return out


# ----------------------------------------------------------------------------------------------
# paths


def path_violations(space: FreeSpace, path: Iterable[Sequence[float]], tol: float = PATH_TOL,
                    speed: float | None = None) -> list[str]:
    """Problems of a path [(east, north[, time]), ...] against the original zones, one line each.

    A segment violates zone Z if it enters Z's interior (by more than tol) or, with a margin,
    comes closer to Z than margin - tol. With `speed`, legs that would need more than it are
    reported too (times must not decrease).
    """
    pts = [tuple(float(c) for c in p) for p in path]
    out: list[str] = []
    shrunk = [z.buffer(-tol) for z in space.zones]
    for i, (a, b) in enumerate(zip(pts, pts[1:])):
        seg = LineString([a[:2], b[:2]]) if a[:2] != b[:2] else Point(a[:2])
        for zid, z, zs in zip(space.ids, space.zones, shrunk):
            if space.margin > tol:
                d = seg.distance(z)
                if d < space.margin - tol:
                    out.append(f"segment {i}: {d:.6g} m from zone {zid}, margin {space.margin:g} m")
            elif seg.intersects(zs):
                out.append(f"segment {i}: enters zone {zid}")
        if speed is not None and len(a) > 2 and len(b) > 2:
            leg = math.hypot(b[0] - a[0], b[1] - a[1])
            if b[2] < a[2] - 1e-9 or leg > speed * (b[2] - a[2]) * (1 + 1e-9) + 1e-6:
                out.append(f"segment {i}: {leg:.6g} m in {b[2] - a[2]:.6g} s is faster than {speed:g} m/s")
    return out


# ----------------------------------------------------------------------------------------------
# attaching to a Problem


def default_horizon(problem: Any, space: FreeSpace) -> float:
    """A generous planning horizon: 100 times the time to chase across the whole scene and round every zone.

    Scene size L is the diagonal of the box holding starts, homes, targets at t = 0 and zones;
    P is the total perimeter of the (grown, merged) zones; the chase gains (s_min - v_max) m/s.
    Horizon = latest start time + 100 (n + 1) (L + P) / (s_min - v_max).
    """
    pts = [problem.start, problem.home, problem.tpos]
    xmin, ymin, xmax, ymax = space.union.bounds
    allp = np.concatenate([*pts, [[xmin, ymin], [xmax, ymax]]])
    L = float(np.hypot(*(allp.max(axis=0) - allp.min(axis=0))))
    P = float(space.union.length)
    vmax = float(np.max(np.hypot(problem.tvel[:, 0], problem.tvel[:, 1]))) if problem.n else 0.0
    gain = float(np.min(problem.speed)) - vmax
    return float(np.max(problem.start_time)) + 100.0 * (problem.n + 1) * (L + P + 1.0) / gain


def attach_zones(problem: Any, scenario: Any) -> Any:
    """The problem with its zone geometry attached (Problem.catch/go_home/corners then route round it).

    Raises UnreachableError (one line) when a target cannot be caught by any vehicle from its start
    within the horizon, or when a vehicle's home cannot be reached from its start.
    """
    polys = [zone_polygon(i, o) for i, o in enumerate(scenario.obstacles)]
    space = FreeSpace(polys, [o.id for o in scenario.obstacles], scenario.planner.obstacle_margin_m)
    space.horizon_s = (float(scenario.planner.horizon_s) if scenario.planner.horizon_s is not None
                       else default_horizon(problem, space))
    p = replace(problem, zones=space)
    for k in range(p.k):
        if not np.isfinite(space.distance_to_point(p.start[k, 0], p.start[k, 1], *p.home[k])):
            raise UnreachableError(f"vehicles[{k}].home: vehicle {p.vehicle_ids[k]} cannot reach its home from its "
                                   "start without entering a no-fly zone")
    for j in range(p.n):
        if not any(np.isfinite(space.catch(p, k, j, p.start[k, 0], p.start[k, 1], p.start_time[k]))
                   for k in range(p.k)):
            raise UnreachableError(f"targets[{j}]: target {p.target_ids[j]} cannot be caught by any vehicle within "
                                   f"the planning horizon of {space.horizon_s:g} s (it stays inside a no-fly zone, "
                                   f"or the zones wall it off from every vehicle)")
    return p


def free_space_of(scenario: Any) -> FreeSpace:
    """The free-space geometry of a scenario's zones (no horizon), e.g. for checking missions."""
    polys = [zone_polygon(i, o) for i, o in enumerate(scenario.obstacles)]
    return FreeSpace(polys, [o.id for o in scenario.obstacles], scenario.planner.obstacle_margin_m)
