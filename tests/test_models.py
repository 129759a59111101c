"""Models: closure at the apex and the seam, meshes, JSON round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from heartspline.errors import InputError
from heartspline.fitting import fit_points
from heartspline.geometry import AxisFrame
from heartspline.models import model_from_dict

from shapes import prolate


@pytest.fixture(scope="module")
def cloud() -> np.ndarray:
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 2 * np.pi, 20_000)
    z = 50 - 50 * np.cos(rng.uniform(0, np.arccos(-0.4), 20_000))
    return prolate(th, z)


FRAME = AxisFrame(origin=[0, 0, 0], axis=[0, 0, 1])


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_closed_models_close_at_apex_and_seam_and_mesh_watertight(kind: str,
                                                                  cloud: np.ndarray) -> None:
    m = fit_points(cloud, kind, frame=FRAME)
    ring = m.evaluate(np.linspace(0, 1, 17), np.zeros(17))
    assert np.ptp(ring, axis=0).max() < 1e-9  # the v = 0 row is one point: the apex pole
    v = np.linspace(0, 1, 21)
    seam = m.evaluate(np.full(21, 1 - 1e-12), v) - m.evaluate(np.zeros(21), v)
    assert np.abs(seam).max() < 1e-8
    verts, faces = m.mesh((64, 32))
    mesh = trimesh.Trimesh(verts, faces, process=True)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward orientation


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_json_round_trip_is_exact(kind: str, cloud: np.ndarray, tmp_path) -> None:
    m = fit_points(cloud, kind, frame=AxisFrame(origin=[1, 2, 3], axis=[0.1, 0.2, 1]))
    path = tmp_path / "model.json"
    path.write_text(json.dumps(m.to_dict()))
    back = model_from_dict(json.loads(path.read_text()))
    u, v = np.random.default_rng(1).uniform(0, 1, (2, 500))
    assert type(back) is type(m)
    assert np.allclose(back.evaluate(u, v), m.evaluate(u, v), atol=1e-12, rtol=0)
    d = m.to_dict()
    assert d["schema_version"] == 1 and d["units"]["length"] == "mm"


def test_model_derivatives_match_finite_differences(cloud: np.ndarray) -> None:
    for kind in ("cartesian", "cylindrical", "radial"):
        m = fit_points(cloud, kind, frame=FRAME)
        u, v = np.array([0.2, 0.7]), np.array([0.3, 0.8])
        _, su, sv = m.derivatives(u, v)
        h = 1e-6
        assert np.allclose(su, (m.evaluate(u + h, v) - m.evaluate(u - h, v)) / (2 * h), atol=1e-5)
        assert np.allclose(sv, (m.evaluate(u, v + h) - m.evaluate(u, v - h)) / (2 * h), atol=1e-5)
        n = m.normals(u, v)
        centre_dir = m.evaluate(u, v) - m.frame.origin
        radial = centre_dir - np.outer(centre_dir @ m.frame.axis, m.frame.axis)
        assert np.all(np.einsum("ij,ij->i", n, radial) > 0)  # outward


def test_unknown_schema_is_refused() -> None:
    with pytest.raises(InputError, match="schema version 99"):
        model_from_dict({"schema_version": 99})


@pytest.mark.parametrize("kind", ["cylindrical", "cartesian", "radial"])
def test_no_parameters_evaluate_to_no_points(kind: str, cloud: np.ndarray) -> None:
    model = fit_points(cloud, kind, frame=AxisFrame())
    assert model.evaluate([], []).shape == (0, 3)
    assert model.surface.evaluate([], []).shape == (0, model.surface.dim)
    assert model.evaluate_grid([], [0.5]).shape == (0, 1, 3)
