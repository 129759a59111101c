r"""IGES export of a model's B-spline surface for CAD (entity 128), written by hand.

No maintained pure-Python IGES writer exists, so this one module writes the format
itself, following the Initial Graphics Exchange Specification 5.3 (US PRO/IPO-100, 1996):

- the ASCII form (chapter 2): fixed 80-column records, the section letter in column 73
  and the record's sequence number in columns 74-80; the Start (S), Global (G),
  Directory Entry (D), Parameter Data (P) and Terminate (T) sections, in that order.
- free-formatted parameter data: integers, reals with a decimal point and an ``E``
  exponent, Hollerith strings ``nH...``; parameters separated by ``,`` and the record
  ended by ``;``; no number split across records.
- the Global section: its 25 fields (delimiters, product ids, precision, model scale,
  units flag 2 = millimetres, resolution, maximum coordinate, version flag 11 =
  IGES 5.3, drafting standard, dates).
- the Directory Entry: two 80-column records of nine 8-column fields per entity (type,
  parameter-data pointer, status ``00000000`` = visible independent geometry, line
  count, form 0, label).
- the Parameter Data section: data in columns 1-64, the back pointer to the entity's
  first DE record in columns 66-72.
- the Terminate section: the record count of each section.
- the Rational B-Spline Surface Entity, type 128 (chapter 4): ``K1, K2, M1, M2,
  PROP1..5``, the knot vectors ``S(-M1)..S(N1+M1)`` and ``T(-M2)..T(N2+M2)``, the
  weights and control points with the first (u) index varying fastest, and the
  parameter range ``U(0), U(1), V(0), V(1)``. PROP3 = 1 (polynomial), all weights 1.

What is written
---------------
A :class:`~heartspline.models.CartesianModel` is exported **exactly**: its control
net mapped to world mm by the frame (B-splines are affine invariant). Its periodic u
direction is converted to an ordinary *clamped* one on [0, 1] by knot insertion
(Boehm): the net is unwrapped to the ``nu + p`` control points of the extended periodic
knot vector, the knots u = 0 and u = 1 are each inserted until they have multiplicity
p, and the pieces outside [0, 1] are dropped. The shape is unchanged (to rounding,
~1e-13 mm), the seam is a row of coincident control points (PROP1 = 1, closed in u),
and the file holds the most portable form of a B-spline: IGES allows unclamped knot
vectors, but a clamped one is what every reader is built for. The apex is a pole: the
v = 0 row of control points is one point.

A :class:`~heartspline.models.CylindricalModel` or
:class:`~heartspline.models.RadialModel` is not polynomial in x, y, z, so it is first
converted to an equivalent Cartesian B-spline: least squares on a dense (u, v) sample
of the model's world points, periodic in u with the apex row fixed to the apex point,
with the model's own breakpoints subdivided (knot refinement) until the largest
deviation on a separate, denser check grid is below ``tolerance_mm``. The deviation
reached is returned and written into the Start section.
"""

from __future__ import annotations

import datetime as _dt
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from heartspline._atomic import atomic_open
from heartspline._threads import one_blas_thread
from heartspline._typing import FloatArray
from heartspline._version import __version__
from heartspline.errors import InputError
from heartspline.models import SurfaceModel

__all__ = ["CartesianNet", "IgesExport", "cartesian_net", "iges_text", "write_iges"]

_MAX_SUBDIVISION = 16  # finest knot refinement tried when converting a model
_FIT_PER_SPAN = 4  # least-squares samples per knot span and direction
_CHECK_PER_SPAN = 7  # check-grid samples per knot span and direction
_POLE_TOL = 1e-9  # mm: the v = 0 row is a pole when it spans less than this


@dataclass(frozen=True)
class CartesianNet:
    """A clamped, non-rational tensor B-spline surface in world mm (what IGES 128 holds).

    Attributes
    ----------
    knots_u : ndarray, shape (nu + p + 1,)
        Clamped on [0, 1].
    knots_v : ndarray, shape (nv + q + 1,)
        Clamped on [0, 1].
    points : ndarray, shape (nu, nv, 3)
        Control points, world mm.
    degree_u, degree_v : int
    closed_u : bool
        The u = 0 and u = 1 boundaries coincide (the seam of a closed model).
    exact : bool
        The net represents the model exactly (Cartesian input).
    max_deviation_mm : float
        Largest distance between net and model at matching (u, v) on the check grid.
    """

    knots_u: FloatArray
    knots_v: FloatArray
    points: FloatArray
    degree_u: int
    degree_v: int
    closed_u: bool
    exact: bool
    max_deviation_mm: float

    def evaluate_grid(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """Points on the grid ``u x v`` (each in [0, 1]), shape (Mu, Mv, 3), world mm."""
        bu = _design(u, self.knots_u, self.degree_u)
        bv = _design(v, self.knots_v, self.degree_v)
        nu, nv = self.points.shape[:2]
        rows = (bu @ self.points.reshape(nu, -1)).reshape(len(u), nv, 3)
        return np.asarray(np.einsum("bj,ajd->abd", bv, rows, optimize=True))


@dataclass(frozen=True)
class IgesExport:
    """What :func:`write_iges` wrote.

    Attributes
    ----------
    path : Path
    exact : bool
        True for a Cartesian model (its own net), False for a converted one.
    max_deviation_mm : float
        Largest deviation of the written surface from the model on the check grid.
    n_ctrl : (int, int)
        Control points written (u, v).
    degree : (int, int)
    """

    path: Path
    exact: bool
    max_deviation_mm: float
    n_ctrl: tuple[int, int]
    degree: tuple[int, int]


# -- B-spline algebra ------------------------------------------------------------------
def _insert(knots: FloatArray, degree: int, coef: FloatArray, x: float
            ) -> tuple[FloatArray, FloatArray]:
    """Insert ``x`` once (Boehm), any knot vector; ``coef`` (n, ...) -> (n + 1, ...).

    ``Q_i = a_i P_i + (1 - a_i) P_{i-1}`` with ``a_i`` = 1 where ``t_{i+k} <= x``, 0 where
    ``t_i >= x`` and ``(x - t_i) / (t_{i+k} - t_i)`` between, so ``x`` may equal an
    existing knot or an end of the domain.
    """
    k, n = degree, coef.shape[0]
    i = np.arange(n + 1)
    lo = knots[np.minimum(i, len(knots) - 1)]
    hi = knots[np.minimum(i + k, len(knots) - 1)]
    span = np.where(hi > lo, hi - lo, 1.0)
    a = np.where(hi <= x, 1.0, np.where(lo >= x, 0.0, (x - lo) / span))
    a = a.reshape(-1, *([1] * (coef.ndim - 1)))
    prev = np.concatenate([coef[:1], coef])  # P_{i-1}, with P_{-1} unused (a_0 = 1)
    cur = np.concatenate([coef, coef[-1:]])  # P_i, with P_n unused (a_n = 0)
    new = a * cur + (1.0 - a) * prev
    return np.insert(knots, int(np.searchsorted(knots, x, side="right")), x), new


def _clamp_periodic(knots: FloatArray, degree: int, coef: FloatArray
                    ) -> tuple[FloatArray, FloatArray]:
    """Clamped form on [0, 1] of a periodic spline (extended knots, ``coef`` (n, ...))."""
    p = degree
    t = np.asarray(knots, float)
    c = np.concatenate([coef, coef[:p]])  # the n + p control points of the extended knots
    for x in (0.0, 1.0):
        while int(np.sum(t == x)) < p:
            t, c = _insert(t, p, c, x)
    a = int(np.flatnonzero(t == 0.0)[0])
    b = int(np.flatnonzero(t == 1.0)[0])
    out_t = np.concatenate([[0.0], t[a:b + p], [1.0]])
    out_c = c[a - 1:b].copy()
    out_c[-1] = out_c[0]  # equal to rounding; make the seam bitwise closed
    return out_t, out_c


def _subdivide(breaks: FloatArray, m: int) -> FloatArray:
    """Split every interval of the increasing ``breaks`` into ``m`` equal parts."""
    frac = np.arange(m) / m
    inner = (breaks[:-1, None] + np.diff(breaks)[:, None] * frac).ravel()
    return np.concatenate([inner, breaks[-1:]])


def _span_samples(breaks: FloatArray, per_span: int, offset: float) -> FloatArray:
    """``per_span`` points inside every interval of ``breaks``, at fractions (i + offset)/n."""
    frac = (np.arange(per_span) + offset) / per_span
    return np.asarray((breaks[:-1, None] + np.diff(breaks)[:, None] * frac).ravel())


def _periodic_knots(breaks: FloatArray, degree: int) -> FloatArray:
    """Return the extended periodic knots (n + 2p + 1) of breaks 0 = b_0 < ... < b_n = 1."""
    n, p = len(breaks) - 1, degree
    return np.concatenate([breaks[n - p:n] - 1.0, breaks, breaks[1:p + 1] + 1.0])


def _periodic_basis(x: FloatArray, breaks: FloatArray, degree: int) -> FloatArray:
    """Dense wrapped basis (len(x), n) of the periodic spline with one period's ``breaks``."""
    n, p = len(breaks) - 1, degree
    full = _design(np.mod(x, 1.0), _periodic_knots(breaks, p), p)
    full[:, :p] += full[:, n:]
    return np.asarray(full[:, :n])


def _clamped(breaks: FloatArray, degree: int) -> FloatArray:
    return np.concatenate([np.full(degree, breaks[0]), breaks, np.full(degree, breaks[-1])])


def _design(x: FloatArray, knots: FloatArray, degree: int) -> FloatArray:
    """Dense B-spline basis (len(x), n) at ``x`` in ``[t_p, t_n]``, n = len(knots) - p - 1.

    Cox-de Boor's recursion in the order of operations of scipy's
    ``BSpline.design_matrix`` (the same values to the last bit), vectorised over ``x``,
    without importing ``scipy.interpolate`` (0.15-0.2 s).
    """
    t, p = np.asarray(knots, dtype=float), int(degree)
    xs = np.asarray(x, dtype=float)
    n = len(t) - p - 1
    ell = np.clip(np.searchsorted(t, xs, side="right") - 1, p, n - 1)
    h = np.zeros((p + 1, len(xs)))
    h[0] = 1.0
    for j in range(1, p + 1):
        hh = h[:j].copy()
        h[0] = 0.0
        for m in range(1, j + 1):
            xb, xa = t[ell + m], t[ell + m - j]
            same = xb == xa
            w = hh[m - 1] / np.where(same, 1.0, xb - xa)
            h[m - 1] = np.where(same, h[m - 1], h[m - 1] + w * (xb - xs))
            h[m] = np.where(same, 0.0, w * (xs - xa))
    out = np.zeros((len(xs), n))
    rows = np.arange(len(xs))
    for m in range(p + 1):
        out[rows, ell - p + m] = h[m]
    return out


def _lstsq(a: FloatArray, b: FloatArray) -> FloatArray:
    import scipy.linalg

    sol, _, rank, _ = scipy.linalg.lstsq(a, b, lapack_driver="gelsy")
    if rank < a.shape[1]:
        raise InputError(f"the conversion to a Cartesian B-spline is rank deficient ({rank} "
                         f"of {a.shape[1]}); use a larger tolerance_mm")
    return np.asarray(sol)


# -- model -> Cartesian net -------------------------------------------------------------
def _exact_net(model: SurfaceModel) -> CartesianNet:
    s = model.surface
    net = model.frame.to_world(s.control_points)
    ku, cu = (_clamp_periodic(s.knots_u, s.degree_u, net) if s.periodic_u
              else (np.asarray(s.knots_u), net))
    return CartesianNet(ku, np.asarray(s.knots_v), cu, s.degree_u, s.degree_v,
                        bool(s.periodic_u), True, 0.0)


def _fit_net(model: SurfaceModel, breaks_u: FloatArray, breaks_v: FloatArray,
             periodic: bool, pole: FloatArray | None) -> CartesianNet:
    s = model.surface
    p, q = s.degree_u, s.degree_v
    u = _span_samples(breaks_u, _FIT_PER_SPAN, 0.5)
    v = np.concatenate([[0.0], _span_samples(breaks_v, _FIT_PER_SPAN, 0.5), [1.0]])
    if not periodic:
        u = np.concatenate([[0.0], u, [1.0]])
    x = model.evaluate_grid(u, v)  # (Mu, Mv, 3)
    ku = _clamped(breaks_u, p)
    bu = (_periodic_basis(u, breaks_u, p) if periodic
          else _design(u, ku, p))
    kv = _clamped(breaks_v, q)
    bv = _design(v, kv, q)
    nu, nv = bu.shape[1], bv.shape[1]
    first = 1 if pole is not None else 0
    if pole is not None:
        x = x - bv[None, :, 0, None] * pole[None, None, :]
    # min |B_u P B_v^T - X| separates: P = B_u^+ X B_v^{+T} (one direction at a time)
    left = _lstsq(bu, x.reshape(len(u), -1)).reshape(nu, len(v), 3)
    rows = _lstsq(bv[:, first:], np.swapaxes(left, 0, 1).reshape(len(v), -1))
    net = np.empty((nu, nv, 3))
    net[:, first:] = np.swapaxes(rows.reshape(nv - first, nu, 3), 0, 1)
    if pole is not None:
        net[:, 0] = pole
    if periodic:
        ku, net = _clamp_periodic(_periodic_knots(breaks_u, p), p, net)
    return CartesianNet(ku, kv, net, p, q, periodic, False, float("nan"))


def _deviation(model: SurfaceModel, net: CartesianNet, breaks_u: FloatArray,
               breaks_v: FloatArray) -> float:
    u = np.concatenate([[0.0], _span_samples(breaks_u, _CHECK_PER_SPAN, 0.31), [1.0]])
    v = np.concatenate([[0.0], _span_samples(breaks_v, _CHECK_PER_SPAN, 0.31), [1.0]])
    diff = net.evaluate_grid(u, v) - model.evaluate_grid(u, v)
    return float(np.linalg.norm(diff, axis=2).max())


@one_blas_thread  # small least-squares systems: BLAS threads only cost under load
def cartesian_net(model: SurfaceModel, *, tolerance_mm: float = 0.01) -> CartesianNet:
    """Return the clamped Cartesian B-spline surface (world mm) that represents a model.

    Parameters
    ----------
    model : CartesianModel, CylindricalModel or RadialModel
    tolerance_mm : float
        For a non-Cartesian model: the largest allowed deviation from the model, mm.

    Returns
    -------
    CartesianNet
        Exact (the model's own net) for a Cartesian model; otherwise the least-squares
        conversion whose ``max_deviation_mm`` is at most ``tolerance_mm``.

    Raises
    ------
    InputError
        ``tolerance_mm`` is not positive, or it was not reached within a
        16-fold subdivision of the model's knot spans.
    """
    if not tolerance_mm > 0:
        raise InputError(f"tolerance_mm must be positive; got {tolerance_mm}")
    s = model.surface
    bu, bv = s.breakpoints
    if model.kind == "cartesian":
        net = _exact_net(model)
        dev = _deviation(model, net, bu, bv)
        return CartesianNet(net.knots_u, net.knots_v, net.points, net.degree_u,
                            net.degree_v, net.closed_u, True, dev)
    ring = model.evaluate(np.linspace(0.0, 1.0, 9), np.zeros(9))
    pole = ring[0] if np.ptp(ring, axis=0).max() < _POLE_TOL else None
    m, dev, prev = 1, float("inf"), float("inf")
    while m <= _MAX_SUBDIVISION:
        fu, fv = _subdivide(bu, m), _subdivide(bv, m)
        net = _fit_net(model, fu, fv, bool(s.periodic_u), pole)
        dev = _deviation(model, net, fu, fv)
        if dev <= tolerance_mm:
            return CartesianNet(net.knots_u, net.knots_v, net.points, net.degree_u,
                                net.degree_v, net.closed_u, False, dev)
        # give up early when the observed rate cannot reach the tolerance (10x margin)
        left = int(np.log2(_MAX_SUBDIVISION // m))
        if prev < float("inf") and dev * min(1.0, dev / prev) ** left > 10 * tolerance_mm:
            break
        m, prev = 2 * m, dev
    raise InputError(f"the {model.kind} model could not be converted to a Cartesian "
                     f"B-spline within {tolerance_mm} mm (reached {dev:.3g} mm at {m}-fold "
                     f"knot refinement, at most {_MAX_SUBDIVISION}-fold is tried); use a larger "
                     "tolerance_mm")


# -- IGES records -----------------------------------------------------------------------
def _real(x: float) -> str:
    """Shortest exact repr as an IGES real: a decimal point and an upper-case exponent."""
    r = repr(float(x))
    mant, _, exp = r.partition("e")
    if "." not in mant:
        mant += "."
    return mant + ("E" + exp if exp else "")


def _hollerith(text: str) -> str:
    data = text.encode("ascii", "replace").decode("ascii")
    return f"{len(data)}H{data}"


def _pack(tokens: Sequence[str], width: int) -> list[str]:
    """Free-format records of at most ``width`` columns: ``a,b,...;``, no token split."""
    lines: list[str] = []
    cur = ""
    for i, tok in enumerate(tokens):
        item = tok + (";" if i == len(tokens) - 1 else ",")
        if len(item) > width:
            raise InputError(f"an IGES parameter of {len(item)} characters does not fit a "
                             f"{width}-column record")
        if len(cur) + len(item) > width:
            lines.append(cur)
            cur = ""
        cur += item
    lines.append(cur)
    return lines


def _records(lines: Sequence[str], letter: str) -> list[str]:
    return [f"{line:<72}{letter}{n:>7}" for n, line in enumerate(lines, start=1)]


def _entity_128(net: CartesianNet) -> list[str]:
    nu, nv = net.points.shape[:2]
    p, q = net.degree_u, net.degree_v
    head = [128, nu - 1, nv - 1, p, q, int(net.closed_u), 0, 1, 0, 0]
    pts = np.swapaxes(net.points, 0, 1).reshape(-1)  # u index fastest (entity 128)
    reals = np.concatenate([net.knots_u, net.knots_v, np.ones(nu * nv), pts,
                            [0.0, 1.0, 0.0, 1.0]])
    return [str(h) for h in head] + [_real(r) for r in reals]


def _start_lines(model: SurfaceModel, net: CartesianNet, tolerance_mm: float) -> list[str]:
    nu, nv = net.points.shape[:2]
    how = ("exact: the model's own control net mapped to world mm" if net.exact else
           f"a Cartesian B-spline fitted to the model: max deviation "
           f"{net.max_deviation_mm:.3g} mm on the check grid (tolerance {tolerance_mm:g} mm)")
    text = (f"heartspline {__version__}: closed B-spline surface of a {model.kind} heart "
            f"model, world millimetres. IGES 5.3 entity 128 (polynomial: weights 1), "
            f"{nu} x {nv} control points, degree {net.degree_u} x {net.degree_v}; "
            f"u around the long axis (closed, clamped by knot insertion), v apex (a "
            f"pole) to base (open ring). Surface {how}.")
    return textwrap.wrap(text, 72)


def _global_lines(name: str, net: CartesianNet, tolerance_mm: float) -> list[str]:
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d.%H%M%S")
    sender = _hollerith("heartspline")
    fields = ["1H,", "1H;", sender, _hollerith(name), _hollerith(f"heartspline {__version__}"),
              _hollerith("heartspline IGES writer 1"), "32", "38", "6", "308", "15", sender,
              "1.0", "2", "2HMM", "1", "1.0", _hollerith(stamp), _real(tolerance_mm),
              _real(float(np.abs(net.points).max())), "", "", "11", "0", _hollerith(stamp)]
    return _pack(fields, 72)


def iges_text(model: SurfaceModel, name: str, *, tolerance_mm: float = 0.01
              ) -> tuple[str, CartesianNet]:
    """Return the complete IGES file for ``model`` and the net it holds (see write_iges)."""
    net = cartesian_net(model, tolerance_mm=tolerance_mm)
    start = _records(_start_lines(model, net, tolerance_mm), "S")
    glob = _records(_global_lines(name, net, tolerance_mm), "G")
    data = [f"{line:<64} {1:>7}" for line in _pack(_entity_128(net), 64)]
    params = _records(data, "P")
    fields1 = [128, 1, 0, 0, 0, 0, 0, 0]
    fields2 = [128, 0, 0, len(params), 0]
    de_1 = "".join(f"{f:>8}" for f in fields1) + "00000000"
    de_2 = "".join(f"{f:>8}" for f in fields2) + " " * 16 + f"{'HEART':>8}" + f"{0:>8}"
    directory = _records([de_1, de_2], "D")
    term = _records([f"S{len(start):>7}G{len(glob):>7}D{len(directory):>7}"
                     f"P{len(params):>7}"], "T")
    return "\n".join(start + glob + directory + params + term) + "\n", net


def write_iges(model: SurfaceModel, path: str | os.PathLike[str], *,
               tolerance_mm: float = 0.01) -> IgesExport:
    """Write a model's surface as an IGES 5.3 file (one entity 128, world mm).

    Parameters
    ----------
    model : CartesianModel, CylindricalModel or RadialModel
        A Cartesian model is written exactly; the others are converted first (see the
        module notes).
    path : str or path-like
        Target file, conventionally ``.igs`` or ``.iges``.
    tolerance_mm : float
        Largest deviation allowed for a converted model, mm.

    Returns
    -------
    IgesExport
        Path, exactness, the deviation reached, and the size of the net written.

    Raises
    ------
    InputError
        The tolerance cannot be met.
    OutputError
        The file cannot be written.
    """
    target = Path(path)
    text, net = iges_text(model, target.name, tolerance_mm=tolerance_mm)
    with atomic_open(target, "w", encoding="ascii", newline="\n") as fh:
        fh.write(text)
    nu, nv = net.points.shape[:2]
    return IgesExport(target, net.exact, net.max_deviation_mm, (int(nu), int(nv)),
                      (net.degree_u, net.degree_v))
