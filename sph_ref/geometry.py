"""Body profiles: chains of straight segments, circular arcs and cubic splines
(paper section 4).

A *profile* is a chain of *pieces* walked with the fluid on the LEFT. The
outward normal (out of the fluid, into the solid) is the direction of travel
rotated by -90 degrees: ``n = (t_y, -t_x)``. Consecutive pieces whose tangents
agree within :data:`SMOOTH_DEG` (1 degree) form one smooth *arc* (the paper's
"regular" profile, e.g. floor + fillet + wall); elsewhere the join is a
*corner*. At a corner the fluid angle ``alpha`` is ``pi - phi`` with ``phi``
the signed turning angle (left turn positive):

* ``alpha < pi``: concave corner (a tank corner, the toe of the undercut face,
  alpha = 45 degrees there): the offset layers leave a gap that
  :mod:`sph_ref.boundary` fills;
* ``alpha > pi``: convex corner (the obstacle's back edge, 270 degrees, the
  knife edge, 315 degrees): the offset layers overlap and are trimmed.

Scene format (one ``[[bodies]]`` table of a scene TOML, lengths in units of H)::

    name   = "tank"
    slip   = "free"            # or "no-slip"
    u_wall = [ux, uy]          # optional wall velocity in m/s (default 0: fixed walls)
    closed = true              # close the chain back to ``start`` (a line is
                               # added when the last point is not the start)
    start  = [x, y]
    path   = [ {line = [x, y]},                      # straight to the point
               {arc = [x, y], center = [cx, cy]},    # circle arc to the point, the
                                                     # short way round; add
                                                     # ccw = true|false to force the
                                                     # sense (half circles and more)
               {spline = [[x, y], ...]} ]            # cubic spline (scipy) through the
                                                     # points, ending at the last;
                                                     # optional start_tangent /
                                                     # end_tangent = [tx, ty] (clamped
                                                     # ends), else natural ends

Pieces are parametrised by arc length s. Everything here is vectorised over
points; the only Python loops run over the handful of pieces and arcs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

#: joins whose tangents differ by less than this are smooth (one arc)
SMOOTH_DEG = 1.0


def _rot_out(t):
    """Outward normal (paper section 4): the tangent rotated by
    -90 degrees, (t_y, -t_x)."""
    t = np.asarray(t, float)
    return np.stack([t[..., 1], -t[..., 0]], axis=-1)


def _wrap(a):
    """Angle wrapped into (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


# ---------------------------------------------------------------------------
# pieces
# ---------------------------------------------------------------------------

class Piece:
    """One smooth piece, parametrised by arc length s in [0, length]."""

    kind = "piece"
    length: float

    def point(self, s):  # pragma: no cover - interface
        raise NotImplementedError

    def tangent(self, s):  # pragma: no cover - interface
        raise NotImplementedError

    def normal(self, s):
        """Unit normal out of the fluid at arc length s (tangent rotated by -90 deg)."""
        return _rot_out(self.tangent(s))

    def closest(self, x):  # pragma: no cover - interface
        """Nearest point of the piece to each of the points x (P,2): (s (P,), r (P,2), dist (P,))."""
        raise NotImplementedError

    @property
    def a(self):
        return self.point(np.array([0.0]))[0]

    @property
    def b(self):
        return self.point(np.array([self.length]))[0]


class Line(Piece):
    """Straight segment from a to b."""

    kind = "line"

    def __init__(self, a, b):
        self._a = np.asarray(a, float)
        self._b = np.asarray(b, float)
        d = self._b - self._a
        self.length = float(np.hypot(*d))
        if self.length <= 0:
            raise ValueError(f"zero-length line at {self._a.tolist()}")
        self._t = d / self.length

    def point(self, s):
        s = np.asarray(s, float)
        return self._a + s[..., None] * self._t

    def tangent(self, s):
        s = np.asarray(s, float)
        return np.broadcast_to(self._t, s.shape + (2,)).copy()

    def closest(self, x):
        x = np.asarray(x, float).reshape(-1, 2)
        s = np.clip((x - self._a) @ self._t, 0.0, self.length)
        r = self.point(s)
        return s, r, np.hypot(*(x - r).T)


class CircleArc(Piece):
    """Circular arc from a to b about centre c (short way round unless ccw is given)."""

    kind = "arc"

    def __init__(self, a, b, c, ccw=None, tol=1e-6):
        a, b, c = (np.asarray(v, float) for v in (a, b, c))
        self.c = c
        self.R = float(np.hypot(*(a - c)))
        Rb = float(np.hypot(*(b - c)))
        if self.R <= 0 or abs(Rb - self.R) > tol * max(1.0, self.R):
            raise ValueError(f"arc {a.tolist()} -> {b.tolist()}: ends not equidistant from centre "
                             f"{c.tolist()} ({self.R} vs {Rb})")
        self.th0 = float(np.arctan2(*(a - c)[::-1]))
        dth = float(_wrap(np.arctan2(*(b - c)[::-1]) - self.th0))
        if ccw is True and dth <= 0:
            dth += 2 * np.pi
        elif ccw is False and dth >= 0:
            dth -= 2 * np.pi
        if dth == 0:
            raise ValueError("zero-length arc")
        self.sign = 1.0 if dth > 0 else -1.0
        self.dth = abs(dth)
        self.length = self.R * self.dth

    def _theta(self, s):
        return self.th0 + self.sign * np.asarray(s, float) / self.R

    def point(self, s):
        th = self._theta(s)
        return self.c + self.R * np.stack([np.cos(th), np.sin(th)], axis=-1)

    def tangent(self, s):
        th = self._theta(s)
        return self.sign * np.stack([-np.sin(th), np.cos(th)], axis=-1)

    def closest(self, x):
        x = np.asarray(x, float).reshape(-1, 2)
        d = x - self.c
        phi = self.sign * _wrap(np.arctan2(d[:, 1], d[:, 0]) - self.th0)
        phi = np.where(phi < 0, phi + 2 * np.pi, phi)           # [0, 2 pi)
        inside = phi <= self.dth
        # outside the angular range: the nearer end
        ra, rb = self.point(np.array([0.0, self.length]))
        da, db = np.hypot(*(x - ra).T), np.hypot(*(x - rb).T)
        s = np.where(inside, phi * self.R, np.where(da <= db, 0.0, self.length))
        r = self.point(s)
        return s, r, np.hypot(*(x - r).T)


class Spline(Piece):
    """Cubic spline (scipy CubicSpline, chord-length parameter) through points,
    re-parametrised by arc length with a fine table."""

    kind = "spline"

    def __init__(self, pts, start_tangent=None, end_tangent=None, n_table=4001):
        pts = np.asarray(pts, float)
        if len(pts) < 2:
            raise ValueError("a spline needs at least two points")
        chord = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(chord <= 0):
            raise ValueError("spline points must be distinct")
        u = np.concatenate([[0.0], np.cumsum(chord)])
        bc = []
        for t in (start_tangent, end_tangent):
            if t is None:
                bc.append((2, np.zeros(2)))
            else:
                t = np.asarray(t, float)
                bc.append((1, t / np.hypot(*t)))
        periodic = (len(pts) > 3 and np.allclose(pts[0], pts[-1])
                    and start_tangent is None and end_tangent is None)
        self.cs = CubicSpline(u, pts, bc_type="periodic" if periodic else tuple(bc))
        self.d1 = self.cs.derivative(1)
        self.d2 = self.cs.derivative(2)
        self.U = u[-1]
        # arc-length table by Simpson on a fine grid in u
        uu = np.linspace(0.0, self.U, 2 * n_table - 1)
        sp = np.hypot(*self.d1(uu).T)
        du = uu[1] - uu[0]
        seg = du / 3.0 * (sp[0:-2:2] + 4 * sp[1:-1:2] + sp[2::2])
        self._u = uu[::2]
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._s[-1])
        self._tree = cKDTree(self.cs(self._u))

    def u_of_s(self, s):
        """Chord parameter for arc length s (table inverse, then one Newton step)."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        u = np.interp(s, self._s, self._u)
        s0 = np.interp(u, self._u, self._s)
        return np.clip(u + (s - s0) / np.hypot(*self.d1(u).T), 0.0, self.U)

    def s_of_u(self, u):
        return np.interp(np.asarray(u, float), self._u, self._s)

    def point(self, s):
        return self.cs(self.u_of_s(s))

    def tangent(self, s):
        d = self.d1(self.u_of_s(s))
        return d / np.hypot(d[..., 0], d[..., 1])[..., None]

    def closest(self, x):
        x = np.asarray(x, float).reshape(-1, 2)
        _, k = self._tree.query(x)
        u = self._u[k]
        for _ in range(8):  # Newton on (r(u) - x).r'(u) = 0
            r, d1, d2 = self.cs(u), self.d1(u), self.d2(u)
            f = np.einsum("pk,pk->p", r - x, d1)
            fp = np.einsum("pk,pk->p", d1, d1) + np.einsum("pk,pk->p", r - x, d2)
            u = np.clip(u - f / np.where(fp > 0, fp, 1.0), 0.0, self.U)
        r = self.cs(u)
        return self.s_of_u(u), r, np.hypot(*(x - r).T)


# ---------------------------------------------------------------------------
# arcs (smooth chains of pieces) and profiles
# ---------------------------------------------------------------------------

class Arc:
    """A smooth chain of pieces, parametrised by arc length s in [0, length]."""

    def __init__(self, pieces, closed=False):
        self.pieces = list(pieces)
        self.closed = closed
        self.s0 = np.concatenate([[0.0], np.cumsum([p.length for p in self.pieces])])
        self.length = float(self.s0[-1])

    def _split(self, s):
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        k = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.pieces) - 1)
        return s, k

    def _eval(self, s, what):
        s, k = self._split(s)
        out = np.zeros(s.shape + (2,))
        for i, p in enumerate(self.pieces):
            m = k == i
            if m.any():
                out[m] = getattr(p, what)(s[m] - self.s0[i])
        return out

    def point(self, s):
        """Point at arc length s."""
        return self._eval(s, "point")

    def tangent(self, s):
        """Unit tangent (direction of travel) at arc length s."""
        return self._eval(s, "tangent")

    def normal(self, s):
        """Unit normal out of the fluid at arc length s."""
        return _rot_out(self.tangent(s))

    def closest(self, x):
        """Nearest point on the arc: (s, r, dist) for points x (P,2)."""
        x = np.asarray(x, float).reshape(-1, 2)
        best = (np.zeros(len(x)), np.zeros((len(x), 2)), np.full(len(x), np.inf))
        for i, p in enumerate(self.pieces):
            s, r, d = p.closest(x)
            m = d < best[2]
            best[0][m] = s[m] + self.s0[i]
            best[1][m] = r[m]
            best[2][m] = d[m]
        return best


@dataclass
class Corner:
    """A corner between arc ``prev`` (ending) and arc ``next`` (starting) at ``vertex``.

    ``phi``: signed turning angle (left, towards the fluid, positive);
    ``alpha = pi - phi``: the fluid angle; ``concave`` when alpha < pi.
    ``n_in``/``n_out``: the outward normals of the two arcs at the vertex.
    """

    vertex: np.ndarray
    prev: int
    next: int
    phi: float
    n_in: np.ndarray
    n_out: np.ndarray

    @property
    def alpha(self) -> float:
        return float(np.pi - self.phi)

    @property
    def concave(self) -> bool:
        return self.phi > 0

    @property
    def pseudo_normal(self) -> np.ndarray:
        v = self.n_in + self.n_out
        nv = np.hypot(*v)
        if nv < 1e-12:  # a cusp: fall back to the incoming normal
            return self.n_in
        return v / nv


@dataclass
class Profile:
    """A body profile: smooth arcs joined at corners, fluid on the left.

    ``pieces``: the chain as given; ``arcs``: the smooth arcs; ``corners``:
    the corners (for a closed chain also the one at the start, if any);
    ``slip``: True for free slip; ``u_wall``: wall velocity (fixed walls: 0).
    """

    pieces: list
    closed: bool = False
    slip: bool = True
    name: str = "body"
    u_wall: tuple = (0.0, 0.0)
    arcs: list = field(default_factory=list)
    corners: list = field(default_factory=list)

    def __post_init__(self):
        if not self.arcs:
            self.arcs, self.corners = _group(self.pieces, self.closed)

    # -- sampling ------------------------------------------------------------
    @property
    def length(self) -> float:
        return float(sum(a.length for a in self.arcs))

    def sample(self, ds: float):
        """Body nodes every ds by arc length (paper section 4), arc by arc.

        Each arc of length L gets n = max(1, round(L/ds)) nodes at the midpoints
        of n equal sub-intervals, so that no node sits on a corner.
        Returns (points (K,2), normals (K,2) out of the fluid).
        """
        pts, nrm = [], []
        for arc in self.arcs:
            n = max(1, int(round(arc.length / ds)))
            s = (np.arange(n) + 0.5) * arc.length / n
            pts.append(arc.point(s))
            nrm.append(arc.normal(s))
        return np.vstack(pts), np.vstack(nrm)

    # -- nearest point -------------------------------------------------------
    def _nearest(self, x):
        """Nearest arc, its parameter, the point and distance, for points x (P,2)."""
        x = np.asarray(x, float).reshape(-1, 2)
        P = len(x)
        ia = np.zeros(P, dtype=np.int64)
        s = np.zeros(P)
        r = np.zeros((P, 2))
        d = np.full(P, np.inf)
        for k, arc in enumerate(self.arcs):
            sk, rk, dk = arc.closest(x)
            m = dk < d
            ia[m], s[m], r[m], d[m] = k, sk[m], rk[m], dk[m]
        return ia, s, r, d

    def closest(self, points):
        """Nearest point on the profile: (r_s (P,2), dist (P,), normal (P,2)).

        ``normal`` is the outward unit normal seen from the point: the arc's
        normal at r_s when r_s lies inside an arc (or at a smooth join or an open
        end); at a corner vertex, the unit vector from the vertex towards the
        point, oriented out of the fluid (so for a boundary particle
        ``r_b - r_s = dist * normal`` everywhere).
        """
        x = np.asarray(points, float).reshape(-1, 2)
        ia, s, r, d = self._nearest(x)
        n = np.zeros_like(r)
        sign = np.zeros(len(x))
        for k, arc in enumerate(self.arcs):
            m = ia == k
            if m.any():
                n[m] = arc.normal(s[m])
        # corners: points whose nearest point is the vertex
        scale = max(1.0, max(np.abs(a.point(np.array([0.0]))).max() for a in self.arcs))
        for c in self.corners:
            at = np.hypot(*(r - c.vertex).T) <= 1e-12 * scale
            if not at.any():
                continue
            dv = x[at] - c.vertex
            dd = np.hypot(*dv.T)
            side = np.sign(dv @ c.pseudo_normal)
            side = np.where(side == 0, 1.0, side)
            nn = np.where((dd > 1e-14 * scale)[:, None],
                          side[:, None] * dv / np.where(dd > 0, dd, 1.0)[:, None],
                          c.pseudo_normal)
            n[at] = nn
        return r, d, n

    def signed_distance(self, points):
        """Distance to the profile, positive on the solid side (right of the chain).

        The side is decided by the outward normal at the nearest point, the
        corner pseudo-normal at a vertex (exact for closed chains); beyond the
        ends of an open chain, by the end normal.
        """
        x = np.asarray(points, float).reshape(-1, 2)
        r, d, n = self.closest(x)
        side = np.einsum("pk,pk->p", x - r, n)
        return np.where(side > 0, d, -d)

    def inside_solid(self, points):
        """True where the point lies strictly on the solid side of this profile."""
        return self.signed_distance(points) > 0


def _group(pieces, closed):
    """Split a chain of pieces into smooth arcs and corners (SMOOTH_DEG rule)."""
    n = len(pieces)
    if n == 0:
        raise ValueError("empty profile")
    cos_tol = np.cos(np.radians(SMOOTH_DEG))

    def turn(p, q):
        t1 = p.tangent(np.array([p.length]))[0]
        t2 = q.tangent(np.array([0.0]))[0]
        return float(np.arctan2(t1[0] * t2[1] - t1[1] * t2[0], t1 @ t2)), t1 @ t2 >= cos_tol

    joins = [turn(pieces[i], pieces[i + 1]) for i in range(n - 1)]
    is_corner = [not smooth for _, smooth in joins]
    if closed:
        phi_c, smooth_c = turn(pieces[-1], pieces[0])
        if not smooth_c:
            groups_start = [0]
        else:
            # rotate so that the chain starts just after a corner (if there is one)
            if any(is_corner):
                k = is_corner.index(True) + 1
                pieces = pieces[k:] + pieces[:k]
                return _group(pieces, closed)
            return [Arc(pieces, closed=True)], []
    # walk and group
    arcs, corners = [], []
    cur = [pieces[0]]
    for i in range(n - 1):
        if is_corner[i]:
            arcs.append(Arc(cur))
            cur = []
        cur.append(pieces[i + 1])
    arcs.append(Arc(cur))

    def mk(ia, ib):
        A, B = arcs[ia], arcs[ib]
        t1 = A.tangent(np.array([A.length]))[0]
        t2 = B.tangent(np.array([0.0]))[0]
        phi = float(np.arctan2(t1[0] * t2[1] - t1[1] * t2[0], t1 @ t2))
        return Corner(vertex=B.point(np.array([0.0]))[0], prev=ia, next=ib, phi=phi,
                      n_in=_rot_out(t1), n_out=_rot_out(t2))

    corners = [mk(k, k + 1) for k in range(len(arcs) - 1)]
    if closed:
        corners.append(mk(len(arcs) - 1, 0))
    return arcs, corners


# ---------------------------------------------------------------------------
# scene specification
# ---------------------------------------------------------------------------

def _pt(v, H, what):
    v = np.asarray(v, float)
    if v.shape != (2,):
        raise ValueError(f"{what}: expected [x, y], got {v.tolist()}")
    return v * H


def profile_from_spec(spec: dict, H: float) -> Profile:
    """Build a :class:`Profile` from one ``[[bodies]]`` table (lengths in units of H).

    See the module docstring for the format. Raises ValueError with the body's
    name and the offending piece on a malformed table.
    """
    name = str(spec.get("name", "body"))
    try:
        slip_s = str(spec.get("slip", "free"))
        if slip_s not in ("free", "no-slip"):
            raise ValueError(f"slip must be 'free' or 'no-slip', got {slip_s!r}")
        closed = bool(spec.get("closed", False))
        cur = _pt(spec["start"], H, "start")
        start = cur.copy()
        pieces = []
        for k, item in enumerate(spec.get("path", [])):
            where = f"path[{k}]"
            if "line" in item:
                nxt = _pt(item["line"], H, where)
                pieces.append(Line(cur, nxt))
            elif "arc" in item:
                nxt = _pt(item["arc"], H, where)
                c = _pt(item["center"], H, where + ".center")
                pieces.append(CircleArc(cur, nxt, c, ccw=item.get("ccw")))
            elif "spline" in item:
                pts = np.asarray(item["spline"], float) * H
                if pts.ndim != 2 or pts.shape[1] != 2:
                    raise ValueError(f"{where}: spline needs [[x, y], ...]")
                st = item.get("start_tangent")
                et = item.get("end_tangent")
                pieces.append(Spline(np.vstack([cur, pts]), st, et))
                nxt = pts[-1]
            else:
                raise ValueError(f"{where}: expected one of line, arc, spline; got {sorted(item)}")
            cur = np.asarray(nxt, float)
        if not pieces:
            raise ValueError("empty path")
        if closed and np.hypot(*(cur - start)) > 1e-9 * max(1.0, H):
            pieces.append(Line(cur, start))
        uw = tuple(float(v) for v in spec.get("u_wall", (0.0, 0.0)))
        return Profile(pieces, closed=closed, slip=(slip_s == "free"), name=name, u_wall=uw)
    except (KeyError, ValueError, TypeError) as e:
        raise ValueError(f"body {name!r}: {e}") from None


def inside_solid(points, profiles):
    """True where a point lies on the solid side of any profile (in a body or out of the tank)."""
    x = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros(len(x), dtype=bool)
    for p in profiles:
        out |= p.inside_solid(x)
    return out
