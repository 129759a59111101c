"""LV meshes with oblique base rims, any orientation: axis found, rim followed, exact volume."""

from __future__ import annotations

import numpy as np
import pytest

import heartspline as hs
from heartspline.fitting.axis import find_axis
from heartspline.fitting.prepare import prepare
from heartspline.geometry import AxisFrame
from heartspline.phantom.meshes import cut_ellipsoid_volume_ml, lv_mesh, lv_mesh_pair

AXES = {"x": [1.0, 0.0, 0.0], "y": [0.0, -1.0, 0.0], "z": [0.0, 0.0, 1.0],
        "oblique": [0.3, -0.5, 0.8]}
CENTRE = [12.0, -7.0, 30.0]


def _closed_mesh_volume_ml(mesh) -> float:
    """Divergence theorem on the mesh closed by a fan to its (planar) rim's centroid."""
    n_around = int(np.sum(mesh.faces[:, 0] == 0))
    rim = np.arange(1, len(mesh.vertices)).reshape(n_around, -1)[:, -1]
    c = mesh.vertices[rim].mean(axis=0)
    t = mesh.vertices[mesh.faces] - c
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6000)


def test_closed_form_volume_against_the_fine_mesh_and_known_cases() -> None:
    # a plane through the centre halves the ellipsoid; a far plane keeps all of it
    full = 4 / 3 * np.pi * 25 * 22 * 45 / 1000
    assert cut_ellipsoid_volume_ml((25, 22, 45), [0, 0, 1], 0.0) == pytest.approx(full / 2)
    assert cut_ellipsoid_volume_ml((25, 22, 45), [0, 0, 1], 50.0) == pytest.approx(full)
    for tilt in (0.0, 30.0):
        m = lv_mesh(tilt_deg=tilt, axis=AXES["oblique"], centre=CENTRE, n_around=720,
                    n_along=360)
        # the inscribed polyhedron converges from below as h^2: 2e-5 at this size
        assert -4e-5 < _closed_mesh_volume_ml(m) / m.truth["volume_ml"] - 1 < 0
        rim = m.vertices[360::360]  # the last vertex of every meridian
        n = np.asarray(m.truth["rim_normal"])
        assert np.abs((rim - m.truth["rim_point_mm"]) @ n).max() < 1e-9  # in the plane


@pytest.mark.parametrize("axis", list(AXES))
@pytest.mark.parametrize("tilt", [0.0, 10.0, 20.0, 30.0])
def test_volume_of_every_orientation_and_rim_tilt_within_half_a_percent(axis: str,
                                                                        tilt: float) -> None:
    endo, epi = lv_mesh_pair((25.0, 22.0, 45.0), wall_mm=8.0, tilt_deg=tilt,
                             tilt_about_deg=60.0, axis=AXES[axis], centre=CENTRE)
    for mesh in (endo, epi):
        model = hs.fit_points(mesh.vertices)  # no frame: the axis is found
        err = hs.measure(model)["volume_ml"] / mesh.truth["volume_ml"] - 1
        assert abs(err) < 5e-3  # the requirement; measured: below 2e-4 everywhere
        assert abs(err) < 1e-3
        # the found axis is the ellipsoid's, apex -> base
        assert model.frame.axis @ mesh.frame.axis > np.cos(np.radians(1.0))


def test_cartesian_model_follows_the_oblique_rim_too() -> None:
    mesh = lv_mesh(tilt_deg=25.0, axis=AXES["oblique"], centre=CENTRE)
    model = hs.fit_points(mesh.vertices, "cartesian")
    assert abs(hs.measure(model)["volume_ml"] / mesh.truth["volume_ml"] - 1) < 1e-3


def test_v_equals_one_on_the_rim_and_the_base_ring_lies_in_the_rim_plane() -> None:
    mesh = lv_mesh(tilt_deg=30.0, axis=AXES["x"], centre=CENTRE)
    prep = prepare(mesh.vertices)
    assert np.all(prep.v[48::48] > 1 - 1e-3)  # vertex 0 is the apex, then 48 per meridian
    model = hs.fit_points(mesh.vertices)
    ring = model.evaluate(np.arange(200) / 200, np.ones(200))
    n = np.asarray(mesh.truth["rim_normal"])
    assert np.abs((ring - mesh.truth["rim_point_mm"]) @ n).max() < 0.05  # mm


def test_with_the_height_only_parameter_the_oblique_rim_was_extrapolated() -> None:
    # the old behaviour, v a function of height only, is what a known base plane
    # perpendicular to the axis still gives: the surface runs on above the low side
    mesh = lv_mesh(tilt_deg=20.0, axis=AXES["z"], centre=CENTRE)
    frame = AxisFrame(origin=mesh.truth["apex_mm"], axis=[0, 0, 1])
    top = float(((mesh.vertices - frame.origin) @ frame.axis).max())
    flat = hs.fit_points(mesh.vertices, frame=frame, z_base=top)
    follows = hs.fit_points(mesh.vertices, frame=frame)
    truth = mesh.truth["volume_ml"]
    assert hs.measure(flat)["volume_ml"] / truth - 1 > 0.05
    assert abs(hs.measure(follows)["volume_ml"] / truth - 1) < 1e-3


def test_perpendicular_rims_and_slices_keep_the_height_parameter_exactly() -> None:
    mesh = lv_mesh(tilt_deg=0.0, axis=AXES["z"], centre=CENTRE)
    assert prepare(mesh.vertices).param.rim is None
    rng = np.random.default_rng(2)
    th = rng.uniform(0, 2 * np.pi, 50_000)
    z = rng.uniform(0.5, 60.0, 50_000)
    r = 20 * np.sqrt(z / 60)
    cloud = np.c_[r * np.cos(th), r * np.sin(th), z]  # random heights under a flat top
    assert prepare(cloud, frame=AxisFrame()).param.rim is None


def test_axis_from_points_is_snapped_to_world_z_and_sensed_apex_to_base() -> None:
    mesh = lv_mesh(tilt_deg=0.0, axis=[0.01, 0.0, -1.0], centre=CENTRE)  # 0.6 deg off -z
    frame = find_axis(mesh.vertices)
    assert frame.axis.tolist() == [0.0, 0.0, -1.0]
    apex = np.asarray(mesh.truth["apex_mm"])
    assert np.linalg.norm(np.cross(apex - frame.origin, frame.axis)) < 1.0  # mm



def test_a_radial_model_keeps_its_flat_base_so_it_needs_a_perpendicular_rim() -> None:
    # z = z_a + H v^2: the radial model's base is a plane of constant height, so it
    # cannot follow an oblique rim (documented; use cylindrical or cartesian)
    flat = lv_mesh(tilt_deg=0.0, axis=AXES["x"], centre=CENTRE)
    model = hs.fit_points(flat.vertices, "radial")
    assert abs(hs.measure(model)["volume_ml"] / flat.truth["volume_ml"] - 1) < 1e-3
    tilted = lv_mesh(tilt_deg=20.0, axis=AXES["x"], centre=CENTRE)
    over = hs.measure(hs.fit_points(tilted.vertices, "radial"))["volume_ml"]
    assert over / tilted.truth["volume_ml"] - 1 > 0.05  # runs on above the low side
