"""viz helpers: control nets in world mm, plane sections, plane resampling, atomic writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError, OutputError
from heartspline.fitting import distance, fit_points
from heartspline.geometry import AxisFrame
from heartspline.imaging.volume import Volume
from heartspline.models import RadialModel
from heartspline.spline.knots import clamped_uniform, periodic_uniform
from heartspline.spline.surface import BSplineSurface
from heartspline.viz._common import (
    atomic_write,
    control_net_world,
    cross_section,
    mesh_plane_segments,
    plane_section,
    sample_plane,
)

from shapes import prolate

CASE = Path(__file__).parents[1] / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"
Z_AXIS = AxisFrame(origin=[0.0, 0.0, 0.0], axis=[0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def spheroid_points() -> np.ndarray:
    rng = np.random.default_rng(0)
    return prolate(rng.uniform(0, 2 * np.pi, 3000), rng.uniform(0, 70, 3000))


@pytest.fixture(scope="module", params=["cartesian", "cylindrical", "radial"])
def spheroid_model(request, spheroid_points):
    return fit_points(spheroid_points, request.param, frame=Z_AXIS)


def test_control_net_lies_near_the_surface_for_every_model_kind(spheroid_model):
    # A fitted net hugs a smooth convex surface: every point off the apex row within
    # 1.5 mm (measured 0.97 / 0.70 / 0.40 mm). Treating (r, theta, z) or radii as
    # Cartesian points would put them tens of mm away.
    net = control_net_world(spheroid_model)
    assert net.shape == (*spheroid_model.surface.shape, 3)
    assert distance(spheroid_model, net[:, 1:].reshape(-1, 3)).max() < 1.5


def test_radial_net_of_a_constant_radius_lies_exactly_on_the_cylinder():
    nu, nv, p = 8, 5, 3
    surf = BSplineSurface(periodic_uniform(nu, p), clamped_uniform(nv, p),
                          np.full((nu, nv, 1), 12.0), p, p, periodic_u=True)
    frame = AxisFrame(origin=[5.0, -3.0, 2.0], axis=[0.0, 1.0, 1.0])
    model = RadialModel(surf, frame, z_apex=4.0, height=60.0)
    gu, gv = surf.greville()
    net = control_net_world(model)
    exact = model.evaluate_grid(gu, gv)  # r = 12 everywhere, so the net is on the surface
    np.testing.assert_allclose(net, exact, atol=1e-9)


def test_cross_section_of_the_fitted_spheroid_matches_the_exact_circle(spheroid_model):
    for h in (10.0, 35.0, 60.0):
        ring = cross_section(spheroid_model, h)
        r_exact = 30.0 * np.sqrt(1.0 - ((h - 50.0) / 50.0) ** 2)
        assert len(ring) == 129  # 128 meridians, closed
        np.testing.assert_allclose(ring[0], ring[-1])
        np.testing.assert_allclose(ring[:, 2], h, atol=1e-9)  # on the plane exactly
        np.testing.assert_allclose(np.hypot(ring[:, 0], ring[:, 1]), r_exact, atol=0.06)


def test_plane_section_misses_and_rejects_a_zero_normal(spheroid_points):
    model = fit_points(spheroid_points, "cylindrical", frame=Z_AXIS)
    assert plane_section(model, [0, 0, 200.0], [0, 0, 1]).shape == (0, 3)
    with pytest.raises(InputError, match="non-zero"):
        plane_section(model, [0, 0, 10.0], [0, 0, 0])


def test_sample_plane_reproduces_a_linear_field_on_a_tilted_plane():
    z, y, x = np.meshgrid(np.arange(30), np.arange(40), np.arange(50), indexing="ij")
    vol = Volume.from_spacing(np.zeros((30, 40, 50)), (2.0, 1.0, 0.5), origin=(-10, -20, 5))
    w = vol.index_to_world(np.stack([z, y, x], -1).astype(float))
    vol = Volume(w @ np.array([2.0, -3.0, 5.0]) + 7.0, vol.affine)
    frame = AxisFrame(origin=[15.0, 0.0, 20.0], axis=[0.3, -0.2, 1.0])
    img, a, b = sample_plane(vol, frame, 4.0, (-6, -6), (6, 6), 0.7)
    rot = frame.rotation
    s = frame.to_world([0, 0, 4.0]) @ rot[2]
    world = a[None, :, None] * rot[0] + b[:, None, None] * rot[1] + s * rot[2]
    assert img.shape == (len(b), len(a))
    np.testing.assert_allclose(frame.to_local(world)[..., 2], 4.0, atol=1e-9)
    # linear interpolation is exact for a linear field
    np.testing.assert_allclose(img, world @ np.array([2.0, -3.0, 5.0]) + 7.0, atol=1e-9)
    outside, _, _ = sample_plane(vol, frame, 4.0, (200, 200), (210, 210), 1.0)
    assert np.all(np.isnan(outside))


def test_sample_plane_on_a_real_contour_slice_is_that_mri_slice():
    """Sunnybrook SC-HF-I-1 (oblique LPS geometry): the plane of an expert contour slice
    is the DICOM slice the contour was drawn on."""
    if not (CASE / "contours").is_dir():
        pytest.skip(f"real data not found at {CASE.resolve()} (see shared/data/README.md)")
    from scipy.ndimage import map_coordinates

    from heartspline.io.contours import read_sunnybrook

    case = read_sunnybrook(CASE)
    stack = case.stack(18, "endo")
    vol = case.volume.phase(18)
    j = 4
    k = stack.meta["volume_slices"][j]
    pts = stack.slice_points(j)
    h = float(stack.frame.to_local(pts)[:, 2].mean())
    img, a, b = sample_plane(vol, stack.frame, h, (-40, -40), (40, 40), 1.0)
    rot = stack.frame.rotation
    s = stack.frame.to_world([0, 0, h]) @ rot[2]
    idx = vol.world_to_index(a[None, :, None] * rot[0] + b[:, None, None] * rot[1] + s * rot[2])
    np.testing.assert_allclose(idx[..., 0], k, atol=1e-4)  # 1 micrometre at 10 mm slices
    ref = map_coordinates(vol.data[k].astype(float), [idx[..., 1], idx[..., 2]], order=1,
                          cval=np.nan)
    ok = np.isfinite(ref) & np.isfinite(img)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(img[ok], ref[ok], atol=1e-3 * float(np.ptp(vol.data[k])))


def test_atomic_write_leaves_nothing_behind_on_failure(tmp_path):
    def boom(tmp: Path) -> None:
        tmp.write_text("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(tmp_path / "out.txt", boom)
    assert list(tmp_path.iterdir()) == []
    done = atomic_write(tmp_path / "out.txt", lambda t: t.write_text("whole"))
    assert done.read_text() == "whole" and list(tmp_path.iterdir()) == [done]
    with pytest.raises(OutputError, match="does not exist"):
        atomic_write(tmp_path / "missing" / "out.txt", lambda t: t.write_text("x"))


def test_mesh_plane_segments_cut_a_cube_in_its_exact_square():
    """The unit cube's 12 triangles cut at z = 0.3: a square of perimeter 4, on the plane."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    seg = mesh_plane_segments(corners, faces, [0.0, 0.0, 0.3], [0.0, 0.0, 2.0])
    assert seg.shape == (8, 2, 3)  # two triangles per side face
    np.testing.assert_allclose(seg[..., 2], 0.3, atol=1e-15)
    assert np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1).sum() == pytest.approx(4.0, rel=1e-14)
    # Through the top face (every vertex there counts as above): the side triangles that
    # touch it at one corner give zero-length cuts, dropped; the top edges remain, once.
    top = mesh_plane_segments(corners, faces, [0, 0, 1.0], [0, 0, 1])
    assert top.shape == (4, 2, 3)
    np.testing.assert_allclose(top[..., 2], 1.0)
    assert np.linalg.norm(top[:, 1] - top[:, 0], axis=-1).sum() == pytest.approx(4.0)
    assert len(mesh_plane_segments(corners, faces, [0, 0, 2.0], [0, 0, 1])) == 0  # a miss
    with pytest.raises(InputError, match="non-zero"):
        mesh_plane_segments(corners, faces, [0, 0, 0], [0, 0, 0])

