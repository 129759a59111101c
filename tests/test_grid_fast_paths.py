"""The grid fast paths (issue 9, items 4-5) give the numbers of the point-by-point ones.

Each fast path is held to a naive or general reference: the graph measures on block
cells to a cell-by-cell loop, the column-wise slice profile and rim test to the
point-wise ones, the coordinate-row frame change to ``AxisFrame.to_local``, the
power-form patches to the CSR product, the turn-based cylindrical derivatives to the
chain rule. The checks still refuse bad grids.
"""

from __future__ import annotations

import numpy as np
import pytest

from heartspline.errors import FitError, InputError
from heartspline.fitting import fit
from heartspline.fitting.api import _stack_ends
from heartspline.fitting.graph import MAX_GAP_DEG, SPREAD, _cells, _neck, graph_measures
from heartspline.fitting.layout import grid_layout, scan_grid, slice_heights
from heartspline.fitting.parametrize import _profile, _repeat_period, _rim_fit
from heartspline.fitting.prepare import (
    Prepared,
    _clearly_spread,
    check_point_columns,
    check_points,
    cylindrical,
    data_knots,
    fit_prepared,
    grid_local,
    knots_for,
    local_columns,
    prepare,
    prepare_local,
)
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.geometry.cylindrical import to_cylindrical
from heartspline.models import ModelBase
from heartspline.spline._eval import point_basis, tensor_points
from heartspline.spline.basis import wrap_unit
from heartspline.spline.knots import averaging, clamped_uniform, periodic_uniform
from heartspline.spline.surface import BSplineSurface

from shapes import prolate

SEED = 23


def _grid(n: int, m: int, *, start: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """A prolate cup sampled on n rays x m slices (angle-major), world mm."""
    theta = 2 * np.pi * (start + np.arange(n) / n)
    z = 70.0 * np.arange(1, m + 1) / m
    t, zz = np.meshgrid(theta, z, indexing="ij")
    g = prolate(t, zz)
    g[..., 2] += tilt * np.cos(t) * zz / 70.0
    return g


def _naive_measures(rtz: np.ndarray, u: np.ndarray, v: np.ndarray) -> dict[str, float]:
    """The module docstring's measures, cell by cell and band by band (loops, sorts)."""
    rho, theta, z = rtz[:, 0], rtz[:, 1], rtz[:, 2]
    u, v = np.mod(u, 1.0), np.clip(v, 0.0, 1.0)
    nu, nv = _cells(len(rho))
    iu = np.minimum((u * nu).astype(int), nu - 1)
    iv = np.minimum((v * nv).astype(int), nv - 1)
    extent = (np.ptp(z) + rho.mean()) / nv
    layered = spread = opened = 0
    gap_mm = worst = widest = 0.0
    for cell in range(nu * nv):
        sel = iu * nv + iv == cell
        k = int(sel.sum())
        if k < 6:
            continue
        r = np.sort(rho[sel])
        best = np.diff(r)[2:k - 3].max(initial=0.0)
        if best > max(2 * extent, 0.2 * r.mean()):
            layered += k
            gap_mm = max(gap_mm, best)
        # the plane through the cell's centroid; its 2 x 2 system carries 1e-12 I
        a = np.column_stack([u[sel] - u[sel].mean(), v[sel] - v[sel].mean()])
        b = rho[sel] - rho[sel].mean()
        coef = np.linalg.solve(a.T @ a + 1e-12 * np.eye(2), a.T @ b)
        rel = np.sqrt(max(b @ b - coef @ (a.T @ b), 0.0) / k) / rho[sel].mean()
        worst = max(worst, rel)
        spread += k if rel > SPREAD else 0
    low = []
    for j in range(nv):
        sel = iv == j
        if sel.sum() >= 8:
            low.append(np.quantile(rho[sel], 0.1))
            t = np.sort(theta[sel])
            w = np.degrees(max(np.diff(t).max(initial=0.0), t[0] + 2 * np.pi - t[-1]))
            widest = max(widest, w)
            opened += int(sel.sum()) if w > MAX_GAP_DEG else 0
    n = len(rho)
    return {"layered_fraction": layered / n, "layer_gap_mm": gap_mm,
            "spread_fraction": spread / n, "worst_spread": worst, "open_fraction": opened / n,
            "widest_gap_deg": widest, "neck_ratio": _neck(np.asarray(low))}


def _zigzag(g: np.ndarray) -> np.ndarray:
    """Every other ray on a wall 40 % further in: two layers in every cell."""
    out = g.copy()
    out[1::2, :, :2] *= 0.6
    return out


GRIDS = {
    "exact 25 x 40": lambda: _grid(25, 40),
    "exact 100 x 200": lambda: _grid(100, 200),
    "zig-zag 64 x 80": lambda: _zigzag(_grid(64, 80)),
    "noisy 40 x 30": lambda: _grid(40, 30) + np.random.default_rng(SEED).normal(0, 0.3,
                                                                               (40, 30, 3)),
    "rays from a third of a turn": lambda: _grid(48, 50, start=1 / 3),
    "tilted rim": lambda: _grid(36, 45, tilt=4.0),
}


@pytest.mark.parametrize("name", list(GRIDS))
def test_grid_graph_measures_equal_the_cell_by_cell_loop(name: str) -> None:
    g = GRIDS[name]()
    n, m = g.shape[:2]
    frame = AxisFrame(origin=[0.3, -0.2, -1.0], axis=[0.02, -0.01, 1.0])
    prep = prepare(g.reshape(-1, 3), frame=frame)
    rtz = to_cylindrical(frame.to_local(g.reshape(-1, 3)))
    u, v = prep.param.uv(rtz)
    naive = _naive_measures(rtz, u, v)
    for shape in (None, (n, m)):
        fast = graph_measures(rtz, u, v, grid_shape=shape)
        for key, want in naive.items():
            assert fast[key] == pytest.approx(want, rel=1e-9, abs=1e-12), (name, shape, key)
    without = graph_measures(rtz, u, v, around=False, grid_shape=(n, m))
    assert "open_fraction" not in without and without["neck_ratio"] == fast["neck_ratio"]


def _grid_prepared(local_grid: np.ndarray, frame: AxisFrame
                   ) -> tuple[Prepared, np.ndarray, np.ndarray]:
    """A local (n, m, 3) grid moved to world and prepared as the fit's grid path does."""
    n, m = local_grid.shape[:2]
    world = frame.to_world(local_grid.reshape(-1, 3)).reshape(n, m, 3)
    local = grid_local(world, frame, True)[0]  # its heights come back within rounding
    prep, rtz = prepare_local(local, "cylindrical", frame, True, False, None, None,
                              grid_shape=(n, m))
    return prep, rtz, local


@pytest.mark.parametrize("name", ["exact 25 x 40", "exact 100 x 200", "zig-zag 64 x 80"])
def test_grid_graph_measures_from_a_known_layout_equal_the_cell_by_cell_loop(name: str
                                                                            ) -> None:
    """Grids in their slices' own frame: one height per column, so the layout is known."""
    g = GRIDS[name]()
    n, m = g.shape[:2]
    prep, rtz, _ = _grid_prepared(g, AxisFrame(origin=[0.3, -0.2, -1.0],
                                               axis=[0.02, -0.01, 1.0]))
    assert prep.layout is not None and prep.layout.v_cols is not None
    naive = _naive_measures(rtz, prep.u, prep.v)
    fast = graph_measures(rtz, prep.u, prep.v, grid_shape=(n, m), layout=prep.layout)
    for key, want in naive.items():
        assert fast[key] == pytest.approx(want, rel=1e-9, abs=1e-12), (name, key)


def test_the_grid_scan_holds_the_grids_own_extremes_and_angles() -> None:
    frame = AxisFrame(origin=[2.0, -1.0, -3.0], axis=[0.05, 0.02, 1.0])
    for g in (_grid(30, 20), _grid(36, 45, tilt=4.0), _grid(48, 50, start=1 / 3)):
        n, m = g.shape[:2]
        local = grid_local(frame.to_world(g.reshape(-1, 3)).reshape(n, m, 3), frame, True)[0]
        rtz = cylindrical(local)
        scan = scan_grid(rtz, (n, m))
        u = rtz[:, 1].reshape(n, m) / (2 * np.pi)
        z = rtz[:, 2].reshape(n, m)
        np.testing.assert_array_equal(scan.u, u.ravel())
        np.testing.assert_array_equal(scan.u_low, u.min(axis=1))
        np.testing.assert_array_equal(scan.u_high, u.max(axis=1))
        np.testing.assert_array_equal(scan.z_low, z.min(axis=0))
        np.testing.assert_array_equal(scan.z_high, z.max(axis=0))
        assert scan.z_range == (z.min(), z.max())
        heights = slice_heights(rtz[:, 2].copy(), (n, m))
        assert (scan.heights is None) == (heights is None)
        if heights is not None:
            np.testing.assert_array_equal(scan.heights, heights)
        # the rim test from the scan decides as the one that reduces the grid itself
        z_apex = float(z.min()) - 5.0
        a, b = _rim_fit(rtz, z_apex, (n, m), scan), _rim_fit(rtz, z_apex, (n, m))
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            np.testing.assert_array_equal(a, b)


def test_collinearity_shortcut_agrees_with_the_eigenvalues() -> None:
    rng = np.random.default_rng(SEED)
    for spread in (1.0, 1e-3, 1e-5, 1e-6, 1e-7, 1e-8, 0.0):
        pts = np.outer(rng.uniform(-50, 50, 500), [0.6, 0.8, 0.0]) + np.array([100.0, -20.0, 7.0])
        pts[:, 2] += spread * rng.normal(size=500)
        mean = pts.mean(axis=0)
        cov = (pts - mean).T @ (pts - mean) / len(pts)
        ev = np.sqrt(np.abs(np.linalg.eigvalsh(cov)))[::-1]
        refused = ev[1] <= 1e-7 * ev[0]
        if _clearly_spread(cov):
            assert not refused, spread
        if refused:
            with pytest.raises(InputError, match="collinear"):
                check_points(pts)
        else:
            check_points(pts)


def test_the_layout_holds_only_what_every_row_and_column_share() -> None:
    frame = AxisFrame(origin=[2.0, -1.0, -3.0], axis=[0.05, 0.02, 1.0])
    g = _grid(30, 20)
    prep, _, local = _grid_prepared(g, frame)
    heights = slice_heights(local[:, 2].copy(), (30, 20))
    assert heights is not None  # within rounding of the frame change
    np.testing.assert_allclose(heights, g[0, :, 2], rtol=0, atol=1e-12)
    moved = local[:, 2].copy()
    moved[5 * 20 + 7] += 1e-6  # one point of slice 7 a micrometre off: not one height
    assert slice_heights(moved, (30, 20)) is None
    lay = prep.layout
    assert lay is not None and lay.separable and lay.u_rows is not None
    assert lay.v_cols is not None
    np.testing.assert_array_equal(np.tile(lay.v_cols, 30), prep.v)
    np.testing.assert_allclose(lay.u_rows, np.arange(30) / 30, rtol=0, atol=1e-12)
    turned = prep.u.copy()
    turned[3 * 20 + 4] += 1e-9  # one ray of row 3 turned: the row keeps no single u
    assert grid_layout((30, 20), turned, lay.v_cols).u_rows is None
    # columns dense enough along v to move the knots to the data's shares: the same
    # knots from the m columns' v as from all n m points'
    v_cols = np.sort(np.random.default_rng(SEED).uniform(0.1, 1.0, 2000) ** 0.7)
    kv = knots_for((16, 12), (3, 3), True)[1]
    placed = data_knots(v_cols, kv, 3)
    assert not np.array_equal(placed, kv)
    np.testing.assert_allclose(placed, data_knots(np.tile(v_cols, 30), kv, 3), rtol=0,
                               atol=1e-14)
    tilted = _grid_prepared(_grid(36, 45, tilt=4.0), frame)[0]
    assert tilted.layout is not None and tilted.layout.v_cols is None  # an oblique rim


def test_scattered_graph_measures_equal_the_cell_by_cell_loop() -> None:
    rng = np.random.default_rng(SEED)
    pts = prolate(rng.uniform(0, 2 * np.pi, 6000), rng.uniform(1, 70, 6000))
    pts[:1500, :2] *= 0.5  # an inner layer under a quarter of the points
    prep = prepare(pts, frame=AxisFrame())
    rtz = to_cylindrical(pts)
    u, v = prep.param.uv(rtz)
    fast, naive = graph_measures(rtz, u, v), _naive_measures(rtz, u, v)
    assert naive["layered_fraction"] > 0.1  # the loop sees the layers, and so does the fast
    for key, want in naive.items():
        assert fast[key] == pytest.approx(want, rel=1e-9, abs=1e-12), key


def test_bad_grids_are_still_refused() -> None:
    frame = AxisFrame()
    with pytest.raises(FitError, match="not a single-valued surface"):
        fit(ContourStack.from_grid(_zigzag(_grid(64, 80)), frame))
    # interpolated, the same two layers gave 97 ml for the one layer's 148, unwarned
    with pytest.raises(FitError, match="not a single-valued surface"):
        fit(ContourStack.from_grid(_zigzag(_grid(64, 80)), frame), method="interpolate")
    line = np.zeros((25, 40, 3))
    line[..., 2] = np.linspace(0, 70, 25 * 40).reshape(25, 40)
    with pytest.raises(InputError, match="collinear"):
        fit(ContourStack.from_grid(line, frame))


@pytest.mark.parametrize("name", list(GRIDS))
def test_column_profile_and_rim_equal_the_point_wise_ones(name: str) -> None:
    g = GRIDS[name]()
    n, m = g.shape[:2]
    rtz = to_cylindrical(g.reshape(-1, 3))
    by_column = _profile(rtz[:, 2], rtz[:, 0], None, (n, m))
    by_point = _profile(rtz[:, 2], rtz[:, 0], None)
    for a, b in zip(by_column[:3], by_point[:3], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=0)
    assert by_column[3] == by_point[3]
    z_apex = float(rtz[:, 2].min()) - 5.0
    rim_grid, rim_points = _rim_fit(rtz, z_apex, (n, m)), _rim_fit(rtz, z_apex)
    assert (rim_grid is None) == (rim_points is None)
    assert (rim_points is None) == (name != "tilted rim") or name.startswith(("noisy", "rays"))
    if rim_points is not None:
        np.testing.assert_array_equal(rim_grid, rim_points)


def test_repeating_heights_are_found_and_give_the_same_parameters() -> None:
    g = _grid(30, 20)
    z = g.reshape(-1, 3)[:, 2].copy()
    assert _repeat_period(z) == 20
    assert _repeat_period(np.random.default_rng(SEED).uniform(0, 70, 600)) is None
    z[77] += 1e-9  # no longer a grid's heights
    assert _repeat_period(z) is None
    prep = prepare(g.reshape(-1, 3), frame=AxisFrame())
    z0 = g.reshape(-1, 3)[:, 2]
    np.testing.assert_array_equal(prep.param.v_of_z(z0), prep.param._v_of_z(z0))


def test_coordinate_rows_give_the_checks_and_the_frame_change_of_the_n3_path() -> None:
    rng = np.random.default_rng(SEED)
    p = rng.normal(0, 30, (2000, 3)) + np.array([120.0, -40.0, 300.0])
    frame = AxisFrame(origin=[118.0, -41.0, 290.0], axis=[0.3, -0.2, 1.0])
    q = check_point_columns(p)
    np.testing.assert_array_equal(q, p.T)
    local = local_columns(frame, q)
    np.testing.assert_allclose(local, frame.to_local(p), rtol=0, atol=1e-12)
    np.testing.assert_allclose(cylindrical(local), to_cylindrical(frame.to_local(p)),
                               rtol=1e-15, atol=1e-12)
    axis = np.array([[0.0, 0.0, 1.0], [-0.0, -0.0, 2.0], [-1.0, -0.0, 3.0], [1e-170, 0, 4]])
    np.testing.assert_array_equal(cylindrical(axis)[:, 1], to_cylindrical(axis)[:, 1])
    for check in (check_points, check_point_columns):
        bad = p.copy()
        bad[[5, 9]] = np.inf
        with pytest.raises(InputError, match=r"2 points contain NaN or inf \(first at index 5"):
            check(bad)
        with pytest.raises(InputError, match="collinear"):
            check(np.outer(np.arange(50.0), [1.0, 2.0, 3.0]))


@pytest.mark.parametrize("meta", [{}, {"slice_spacing_mm": 4.0}, {"n_angles": 25},
                                  {"extent": {"z_apex_mm": -3.0, "z_base_mm": 72.0}}])
@pytest.mark.parametrize("m", [8, 40])
def test_grid_stack_ends_equal_the_stacks_own(meta: dict, m: int) -> None:
    frame = AxisFrame(origin=[1.0, 2.0, -4.0], axis=[0.1, 0.0, 1.0])
    stack = ContourStack.from_grid(frame.to_world(_grid(25, m)), frame, meta=meta)
    ends = _stack_ends(stack, frame.to_local(stack.grid.reshape(-1, 3))[:, 2].reshape(25, m))
    if "extent" in meta:
        want: tuple[float | None, float | None] = (-3.0, 72.0)
    else:
        want = stack.sparse_ends() or (None, None)
    got = (ends["z_apex"], ends["z_base"])
    for a, b in zip(got, want, strict=True):
        assert (a is None and b is None) or a == pytest.approx(b, rel=1e-12, abs=1e-12)


def test_wrap_unit_is_numpys_remainder() -> None:
    x = np.concatenate([np.random.default_rng(SEED).uniform(-5, 5, 1000),
                        [-1e-300, -1e-17, 0.0, 1.0, 3.0, -2.0, 1 - 1e-16]])
    np.testing.assert_array_equal(wrap_unit(x), np.mod(x, 1.0))
    inside = np.random.default_rng(SEED).uniform(0, 1, 100)
    assert wrap_unit(inside) is inside


def _csr_evaluate(s: BSplineSurface, u: np.ndarray, v: np.ndarray, du: int, dv: int
                  ) -> np.ndarray:
    """The CSR product path of :func:`~heartspline.spline._eval.tensor_points`."""
    uu = np.mod(u, 1.0) if s.periodic_u else u
    fu, bu = point_basis(uu, s.knots_u, s.degree_u, du)
    fv, bv = point_basis(v, s.knots_v, s.degree_v, dv)
    return tensor_points(s._unwrapped, fu, bu, fv, bv)


@pytest.mark.parametrize("degrees", [(3, 3), (1, 4), (5, 2), (6, 3)])
@pytest.mark.parametrize("deriv", [(0, 0), (1, 0), (0, 2), (2, 1), (7, 0)])
def test_patch_evaluation_matches_the_csr_product(degrees: tuple[int, int],
                                                  deriv: tuple[int, int]) -> None:
    rng = np.random.default_rng(SEED)
    p, q = degrees
    sites = np.sort(rng.uniform(size=11))
    s = BSplineSurface(periodic_uniform(13, p), averaging(sites, 11, q),
                       rng.normal(size=(13, 11, 3)), p, q, True, np.array([0.0, 1.0, 0.0]))
    u = np.concatenate([rng.uniform(-1, 2, 5000), [0.0, 1.0]])
    v = np.concatenate([rng.uniform(0, 1, 5000), [0.0, 1.0]])
    got, want = s.evaluate(u, v, *deriv), _csr_evaluate(s, u, v, *deriv)
    scale = max(1.0, float(np.abs(want).max()))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
    with pytest.raises(InputError, match="domain"):
        s.evaluate([0.5], [1.5])
    with pytest.raises(InputError, match="domain"):
        s.evaluate([np.nan], [0.5])


def test_cylindrical_grid_derivatives_match_the_chain_rule() -> None:
    cloud = _grid(40, 30)
    model = fit(ContourStack.from_grid(cloud, AxisFrame()), "cylindrical")
    u, v = np.linspace(0, 1, 37), np.linspace(0, 1, 23)
    fast = model.local_derivatives_grid(u, v)
    general = ModelBase.local_derivatives_grid(model, u, v)
    for a, b in zip(fast, general, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-11)
    s, su, sv = model.derivatives_grid(u, v)
    for k, (x, y) in enumerate(zip(model.derivatives(np.repeat(u, 23), np.tile(v, 37)),
                                   (s, su, sv), strict=True)):
        np.testing.assert_allclose(x, y.reshape(-1, 3), rtol=0, atol=1e-10, err_msg=str(k))


def test_grid_fit_is_the_fit_of_its_prepared_points() -> None:
    frame = AxisFrame(origin=[2.0, -1.0, -3.0], axis=[0.05, 0.02, 1.0])
    g = frame.to_world(_grid(50, 60))
    for model in ("cylindrical", "cartesian", "radial"):
        fast = fit(ContourStack.from_grid(g, frame), model)
        prep = prepare(g.reshape(-1, 3), model, frame=frame)
        ku, kv = knots_for((16, 12), (3, 3), True)
        ref = fit_prepared(prep, ku, data_knots(prep.v, kv, 3), (3, 3), 1e-6,
                           grid_shape=(50, 60))
        np.testing.assert_allclose(fast.surface.control_points, ref.surface.control_points,
                                   rtol=0, atol=1e-12 * np.abs(ref.surface.control_points).max())
        u = clamped_uniform(4, 1)  # the lattice is unaffected: a handful of points agree
        assert np.allclose(fast.evaluate(u, u), ref.evaluate(u, u), atol=1e-10)


def test_check_graph_of_a_set_larger_than_its_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    """A subset is checked with its own parameters (the sampled points are not the
    prepared ones); the same verdict as the whole set, which is one layer."""
    from heartspline.fitting import prepare as P

    rng = np.random.default_rng(4)
    theta = rng.uniform(0, 2 * np.pi, 6000)
    z = rng.uniform(0.0, 60.0, 6000)
    r = 20.0 + 2.0 * np.cos(2 * theta)
    pts = np.column_stack([r * np.cos(theta), r * np.sin(theta), z])
    frame = AxisFrame(origin=np.zeros(3), axis=np.array([0.0, 0.0, 1.0]),
                      reference=np.array([1.0, 0.0, 0.0]))
    prep = P.prepare(pts, "cylindrical", frame=frame)
    whole = P.check_graph(prep, pts)
    monkeypatch.setattr(P, "GRAPH_SAMPLE", 1000)
    part = P.check_graph(prep, pts)
    assert part.keys() == whole.keys()
    assert part["layered_fraction"] == pytest.approx(whole["layered_fraction"], abs=0.05)


def test_cylindrical_channels_equal_the_stacked_columns() -> None:
    """The values filled row by row are those of column_stack, bit for bit, either kind."""
    from heartspline.fitting.channels import data_channels
    from heartspline.fitting.parametrize import meridian_parametrization

    rng = np.random.default_rng(3)
    theta = rng.uniform(0.0, 2 * np.pi, 500)
    z = rng.uniform(1.0, 60.0, 500)
    rtz = np.column_stack([20.0 + rng.uniform(0, 5, 500), theta, z])
    local = np.column_stack([rtz[:, 0] * np.cos(theta), rtz[:, 0] * np.sin(theta), z])
    param = meridian_parametrization(rtz)
    for closed in (True, False):
        u, _v, vals, _ = data_channels("cylindrical", local, rtz, param, closed)
        offset = rtz[:, 1] - 2 * np.pi * u if closed else rtz[:, 1]
        np.testing.assert_array_equal(vals, np.column_stack([rtz[:, 0], offset, rtz[:, 2]]))


@pytest.mark.parametrize("order", ["reversed", "shuffled", "shared heights"])
def test_column_profile_of_slices_out_of_order(order: str) -> None:
    """Columns not in apex -> base order, or sharing a height, give the point-wise profile."""
    g = _grid(30, 24)
    cols = {"reversed": np.arange(24)[::-1],
            "shuffled": np.random.default_rng(SEED).permutation(24),
            "shared heights": np.repeat(np.arange(12), 2)}[order]
    g = g[:, cols]
    n, m = g.shape[:2]
    rtz = to_cylindrical(g.reshape(-1, 3))
    by_column = _profile(rtz[:, 2], rtz[:, 0], None, (n, m))
    by_point = _profile(rtz[:, 2], rtz[:, 0], None)
    # shared heights: column sums then added per slice, not point by point (rounding)
    tol = 1e-14 if order == "shared heights" else 1e-15
    for a, b in zip(by_column[:3], by_point[:3], strict=True):
        np.testing.assert_allclose(a, b, rtol=tol, atol=0)
