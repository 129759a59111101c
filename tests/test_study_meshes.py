"""`heartspline fit MESH` on meshes from other tools: axis found, oblique rim, exact truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from heartspline.cli import main
from heartspline.io.mesh import write_mesh
from heartspline.phantom.meshes import lv_mesh


@pytest.mark.parametrize(("axis", "tilt"), [((1.0, 0.0, 0.0), 20.0),
                                            ((0.3, -0.5, 0.8), 30.0)])
def test_fit_of_an_atlas_mesh_in_another_orientation(tmp_path, capsys, axis, tilt):
    mesh = lv_mesh(axis=axis, tilt_deg=tilt, centre=(40.0, -20.0, 100.0))
    path = write_mesh((mesh.vertices, mesh.faces), tmp_path / "lv.stl")
    before = path.read_bytes()
    code = main(["fit", str(path), "--out", str(tmp_path / "o"), "--json", "--no-figures"])
    assert code == 0
    m = json.loads(capsys.readouterr().out)
    assert m["convention"] == "surface"                 # a mesh has no slices
    # the target 0.5 %; measured below 0.01 %
    assert m["volume_ml"] == pytest.approx(mesh.truth["volume_ml"], rel=0.005)
    assert m["fit_rms_mm"] < 0.1
    assert path.read_bytes() == before


def test_a_mesh_that_is_not_one_surface_around_an_axis_is_refused(tmp_path, capsys):
    import trimesh

    torus = trimesh.creation.torus(major_radius=30.0, minor_radius=10.0)
    path = tmp_path / "torus.stl"
    torus.export(path)
    code = main(["fit", str(path), "--out", str(tmp_path / "o"), "-q"])
    assert code == 4
    err = capsys.readouterr().err
    assert err.startswith("heartspline: error:") and "long axis" in err
    assert not (tmp_path / "o" / "metrics.json").exists()
    assert np.isfinite(torus.volume)
