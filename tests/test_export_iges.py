"""IGES export: our own parse-back of every record, and OpenCASCADE reading the surface."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.interpolate import BSpline

from heartspline.errors import InputError
from heartspline.fitting import fit_points
from heartspline.geometry import AxisFrame
from heartspline.io.iges import write_iges
from heartspline.models import ModelBase

from shapes import prolate

KINDS = ["cartesian", "cylindrical", "radial"]
TOL = 0.01  # mm, the default tolerance of a converted model


@pytest.fixture(scope="module")
def models() -> dict[str, ModelBase]:
    """The spheroid fitted by each model kind after a rigid motion of the world."""
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 2 * np.pi, 20_000)
    z = 50 - 50 * np.cos(rng.uniform(0, np.arccos(-0.4), 20_000))
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    rot = AxisFrame(axis=axis).rotation.T
    shift = np.array([-40.0, 25.0, 110.0])
    pts = prolate(th, z) @ rot.T + shift
    return {k: fit_points(pts, k, frame=AxisFrame(origin=shift, axis=axis)) for k in KINDS}


def _parse(text: str) -> dict[str, Any]:
    """A naive IGES reader of the one-entity files we write, checking the record layout."""
    lines = text.split("\n")
    assert lines[-1] == ""
    lines = lines[:-1]
    assert all(len(line) == 80 for line in lines)
    letters = [line[72] for line in lines]
    order = "".join(dict.fromkeys(letters))
    assert order == "SGDPT"
    assert letters == sorted(letters, key="SGDPT".index)  # sections in order, contiguous
    sec = {c: [line for line in lines if line[72] == c] for c in "SGDPT"}
    for recs in sec.values():
        assert [int(r[73:80]) for r in recs] == list(range(1, len(recs) + 1))
    term = sec["T"][0]
    counts = {term[i]: int(term[i + 1:i + 8]) for i in range(0, 32, 8)}
    assert counts == {c: len(sec[c]) for c in "SGDP"}
    d1, d2 = sec["D"]
    f1 = [d1[i:i + 8] for i in range(0, 72, 8)]
    f2 = [d2[i:i + 8] for i in range(0, 72, 8)]
    assert int(f1[0]) == int(f2[0]) == 128
    assert int(f1[1]) == 1  # parameter data start
    assert f1[8] == "00000000"  # visible, independent, geometry
    assert int(f2[3]) == len(sec["P"])  # parameter line count
    assert all(int(r[65:72]) == 1 for r in sec["P"])  # back pointer to DE record 1
    assert all(r[64] == " " for r in sec["P"])
    glob = "".join(r[:72] for r in sec["G"]).rstrip()
    assert glob.startswith("1H,,1H;,") and glob.endswith(";")
    pdata = "".join(r[:64] for r in sec["P"]).rstrip()
    assert pdata.endswith(";") and pdata.count(";") == 1
    tokens = pdata[:-1].split(",")
    ints = [int(t) for t in tokens[:10]]
    etype, k1, k2, m1, m2, prop1, prop2, prop3, prop4, prop5 = ints
    assert etype == 128 and prop3 == 1  # polynomial
    vals = np.array([float(t) for t in tokens[10:]])
    n_s, n_t, n_w = k1 + m1 + 2, k2 + m2 + 2, (k1 + 1) * (k2 + 1)
    assert len(vals) == n_s + n_t + 4 * n_w + 4
    s_knots, t_knots = vals[:n_s], vals[n_s:n_s + n_t]
    weights = vals[n_s + n_t:n_s + n_t + n_w]
    pts = vals[n_s + n_t + n_w:n_s + n_t + 4 * n_w].reshape(k2 + 1, k1 + 1, 3)
    return {"start": " ".join(r[:72].strip() for r in sec["S"]), "global": glob,
            "k": (k1, k2), "degree": (m1, m2), "props": (prop1, prop2, prop4, prop5),
            "knots": (s_knots, t_knots), "weights": weights,
            "points": np.swapaxes(pts, 0, 1),  # (u, v, 3): u index ran fastest
            "range": vals[-4:]}


def _evaluate(parsed: dict[str, Any], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    (ks, kt), (p, q) = parsed["knots"], parsed["degree"]
    bu = BSpline.design_matrix(u, ks, p).toarray()
    bv = BSpline.design_matrix(v, kt, q).toarray()
    return np.einsum("ni,ijd,nj->nd", bu, parsed["points"], bv)


@pytest.mark.parametrize("kind", KINDS)
def test_parsed_file_has_the_model_surface(kind: str, models: dict[str, ModelBase],
                                           tmp_path: Path) -> None:
    model = models[kind]
    res = write_iges(model, tmp_path / "heart.igs")
    parsed = _parse(res.path.read_text(encoding="ascii"))
    (ks, kt), (p, q) = parsed["knots"], parsed["degree"]
    assert (p, q) == res.degree == (model.surface.degree_u, model.surface.degree_v)
    assert (parsed["k"][0] + 1, parsed["k"][1] + 1) == res.n_ctrl
    assert parsed["props"] == (1, 0, 0, 0)  # closed in u, clamped, not periodic
    for knots, deg in ((ks, p), (kt, q)):  # clamped on [0, 1]
        assert np.all(knots[:deg + 1] == 0.0) and np.all(knots[-deg - 1:] == 1.0)
        assert np.all(np.diff(knots) >= 0)
    assert np.all(parsed["weights"] == 1.0)
    assert np.array_equal(parsed["range"], [0.0, 1.0, 0.0, 1.0])
    pts = parsed["points"]
    assert np.array_equal(pts[0], pts[-1])  # the seam is one row of control points
    assert np.ptp(pts[:, 0], axis=0).max() < 1e-9  # the apex is a pole
    u, v = np.random.default_rng(3).uniform(0, 1, (2, 2000))
    err = np.linalg.norm(_evaluate(parsed, u, v) - model.evaluate(u, v), axis=1).max()
    if kind == "cartesian":
        assert res.exact and err < 1e-9 and res.max_deviation_mm < 1e-9
        assert "exact" in parsed["start"]
    else:
        assert not res.exact and err <= TOL and res.max_deviation_mm <= TOL
        assert f"max deviation {res.max_deviation_mm:.3g} mm" in parsed["start"]
    assert ",2,2HMM," in parsed["global"]  # units flag 2: millimetres


def test_tighter_tolerance_refines_the_converted_net(models: dict[str, ModelBase],
                                                     tmp_path: Path) -> None:
    model = models["cylindrical"]
    coarse = write_iges(model, tmp_path / "a.igs", tolerance_mm=0.01)
    fine = write_iges(model, tmp_path / "b.igs", tolerance_mm=1e-4)
    assert fine.max_deviation_mm <= 1e-4 < coarse.max_deviation_mm
    assert fine.n_ctrl[0] > coarse.n_ctrl[0] and fine.n_ctrl[1] > coarse.n_ctrl[1]
    parsed = _parse(fine.path.read_text(encoding="ascii"))
    u, v = np.random.default_rng(4).uniform(0, 1, (2, 2000))
    assert np.linalg.norm(_evaluate(parsed, u, v) - model.evaluate(u, v), axis=1).max() < 1e-4


def test_bad_tolerance_is_refused(models: dict[str, ModelBase], tmp_path: Path) -> None:
    with pytest.raises(InputError, match="tolerance_mm must be positive"):
        write_iges(models["radial"], tmp_path / "a.igs", tolerance_mm=0.0)
    with pytest.raises(InputError, match="could not be converted"):
        write_iges(models["radial"], tmp_path / "a.igs", tolerance_mm=1e-12)
    assert not any(tmp_path.iterdir())


def _static(cls: Any, name: str) -> Any:
    """OCP binds static methods as ``name_s`` in some releases and ``name`` in others."""
    return getattr(cls, f"{name}_s", None) or getattr(cls, name)


@pytest.mark.parametrize("kind", KINDS)
def test_opencascade_reads_the_surface(kind: str, models: dict[str, ModelBase],
                                       tmp_path: Path) -> None:
    pytest.importorskip("OCP", reason="OpenCASCADE reader: pip install 'heartspline[cad]'")
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    model = models[kind]
    res = write_iges(model, tmp_path / "heart.igs")
    reader = IGESControl_Reader()
    assert reader.ReadFile(str(res.path)) == IFSelect_RetDone
    assert reader.TransferRoots() == 1
    explorer = TopExp_Explorer(reader.OneShape(), TopAbs_FACE)
    faces = []
    while explorer.More():
        faces.append(_static(TopoDS, "Face")(explorer.Current()))
        explorer.Next()
    assert len(faces) == 1
    surface = _static(BRep_Tool, "Surface")(faces[0])
    assert surface.Bounds() == pytest.approx((0.0, 1.0, 0.0, 1.0), abs=1e-12)
    assert surface.UDegree() == model.surface.degree_u
    assert surface.IsUClosed() and not surface.IsVClosed()
    # OCC may turn the closed clamped u direction into a periodic one, sharing the seam row
    seam = 1 if surface.IsUPeriodic() else 0
    assert (surface.NbUPoles() + seam, surface.NbVPoles()) == res.n_ctrl
    u, v = np.random.default_rng(5).uniform(0, 1, (2, 300))
    occ = np.array([[p.X(), p.Y(), p.Z()] for p in map(surface.Value, u, v)])
    err = np.linalg.norm(occ - model.evaluate(u, v), axis=1).max()
    assert err < (1e-6 if kind == "cartesian" else TOL)


@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_conversion_basis_is_scipys_to_the_last_bit(degree):
    """The IGES conversion's own Cox-de Boor basis equals BSpline.design_matrix bitwise.

    So the files are the same as when scipy.interpolate was imported to build it.
    """
    from heartspline.io import iges

    rng = np.random.default_rng(degree)
    for trial in range(12):
        breaks = (np.linspace(0.0, 1.0, int(rng.integers(2, 20))) if trial % 3 == 0 else
                  np.sort(np.concatenate([[0.0, 1.0], rng.random(int(rng.integers(1, 12)))])))
        knot_sets = [iges._clamped(breaks, degree)]
        if len(breaks) - 1 >= degree:
            knot_sets.append(iges._periodic_knots(breaks, degree))
        for knots in knot_sets:
            lo, hi = knots[degree], knots[len(knots) - degree - 1]
            x = np.concatenate([[lo, hi], lo + (hi - lo) * rng.random(200),
                                breaks[(breaks >= lo) & (breaks <= hi)]])
            expected = BSpline.design_matrix(x, knots, degree).toarray()
            np.testing.assert_array_equal(iges._design(x, knots, degree), expected)
