"""Mesh export: every format reads back watertight, outward, with its volume and scalars."""

from __future__ import annotations

import re
from pathlib import Path

import meshio
import numpy as np
import pytest
import trimesh

from heartspline._atomic import atomic_open
from heartspline.errors import InputError, OutputError
from heartspline.fitting import fit_points
from heartspline.geometry import AxisFrame
from heartspline.io.mesh import MESH_WRITERS, write_mesh
from heartspline.models import ModelBase

from shapes import prolate

RES = (64, 32)
# Truncated spheroid x^2/30^2 + y^2/30^2 + (z-50)^2/50^2 <= 1, 0 <= z <= 70 (mm^3).
EXACT_VOLUME = np.pi * 30.0**2 * (70.0 - (20.0**3 + 50.0**3) / (3 * 50.0**2))


@pytest.fixture(scope="module")
def model() -> ModelBase:
    """The spheroid fitted after a rigid motion of the world (tilted axis, offset origin)."""
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 2 * np.pi, 20_000)
    z = 50 - 50 * np.cos(rng.uniform(0, np.arccos(-0.4), 20_000))
    axis = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])
    rot = AxisFrame(axis=axis).rotation.T  # local -> world
    shift = np.array([1.0, 2.0, 3.0])
    return fit_points(prolate(th, z) @ rot.T + shift, "cylindrical",
                      frame=AxisFrame(origin=shift, axis=axis))


def _read_vtp(path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    vtk_xml = pytest.importorskip("vtkmodules.vtkIOXML", reason="VTK reads .vtp back")
    from vtkmodules.util.numpy_support import vtk_to_numpy

    reader = vtk_xml.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    poly = reader.GetOutput()
    polys = poly.GetPolys()
    offsets = vtk_to_numpy(polys.GetOffsetsArray())
    assert np.all(np.diff(offsets) == 3)  # triangles only
    faces = vtk_to_numpy(polys.GetConnectivityArray()).reshape(-1, 3)
    pd = poly.GetPointData()
    data = {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}
    return vtk_to_numpy(poly.GetPoints().GetData()), faces, data


def _read(path: Path, fmt: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Vertices, faces and point data of a written file, read by an independent reader."""
    if fmt == "vtp":
        return _read_vtp(path)
    if fmt in ("stl", "obj"):  # STL stores triangle soups: merge coincident corners
        mesh = trimesh.load(path, file_type=fmt, process=True)
        return np.asarray(mesh.vertices), np.asarray(mesh.faces), {}
    m = meshio.read(path, file_format=fmt)
    return m.points, m.cells_dict["triangle"], {k: np.asarray(v) for k, v in m.point_data.items()}


@pytest.mark.parametrize("fmt", sorted(MESH_WRITERS))
def test_each_format_reads_back_watertight_outward_with_the_mesh_volume(
        fmt: str, model: ModelBase, tmp_path: Path) -> None:
    verts, faces = model.mesh(RES)
    own = trimesh.Trimesh(verts, faces, process=False)
    assert own.is_watertight and own.volume > 0
    # the mesh itself is the truncated spheroid to within its fit and faceting error
    assert abs(own.volume / EXACT_VOLUME - 1) < 5e-3
    path = write_mesh(model, tmp_path / f"surface.{fmt}", res=RES)
    v, f, _ = _read(path, fmt)
    back = trimesh.Trimesh(v, f, process=False)
    assert len(v) == len(verts) and len(f) == len(faces)
    assert back.is_watertight and back.is_winding_consistent
    # float32 formats (STL, PLY) round coordinates ~1e-5 mm; the volume moves < 1e-6
    assert back.volume == pytest.approx(own.volume, rel=1e-6)
    assert [p.name for p in tmp_path.iterdir()] == [f"surface.{fmt}"]  # no temp file left


@pytest.mark.parametrize("fmt", ["ply", "vtu", "vtp"])
def test_scalars_are_written_as_point_data(fmt: str, model: ModelBase, tmp_path: Path) -> None:
    verts, faces = model.mesh(RES)
    height = verts @ model.frame.axis
    path = write_mesh((verts, faces), tmp_path / f"s.{fmt}",
                      scalars={"height_mm": height, "radius_mm": lambda v: np.hypot(
                          *model.frame.to_local(v)[:, :2].T)})
    v, _, data = _read(path, fmt)
    assert set(data) >= {"height_mm", "radius_mm"}
    assert np.abs(v - verts).max() < 1e-4  # same vertex order (PLY rounds to float32)
    assert np.allclose(data["height_mm"], height, rtol=0, atol=1e-12)
    radius = np.hypot(*model.frame.to_local(verts)[:, :2].T)
    assert np.allclose(data["radius_mm"], radius, rtol=0, atol=1e-12)


def test_vtp_header_counts_match_without_vtk(model: ModelBase, tmp_path: Path) -> None:
    verts, faces = model.mesh(RES)
    head = write_mesh(model, tmp_path / "a.vtp", res=RES).read_bytes()[:2000].decode("latin-1")
    assert 'type="PolyData"' in head
    assert re.search(rf'NumberOfPoints="{len(verts)}"', head)
    assert re.search(rf'NumberOfPolys="{len(faces)}"', head)


def test_format_override_and_unknown_extension(model: ModelBase, tmp_path: Path) -> None:
    path = write_mesh(model, tmp_path / "surface.dat", res=RES, format="stl")
    assert trimesh.load(path, file_type="stl").is_watertight
    with pytest.raises(InputError, match="cannot write a mesh as 'dat'"):
        write_mesh(model, tmp_path / "surface.dat")


@pytest.mark.parametrize("fmt", ["stl", "obj"])
def test_formats_without_point_data_refuse_scalars(fmt: str, model: ModelBase,
                                                   tmp_path: Path) -> None:
    verts, faces = model.mesh(RES)
    with pytest.raises(InputError, match="cannot hold per-vertex values"):
        write_mesh((verts, faces), tmp_path / f"a.{fmt}", scalars={"h": verts[:, 2]})
    assert not any(tmp_path.iterdir())


def test_bad_meshes_and_scalars_are_rejected(model: ModelBase, tmp_path: Path) -> None:
    verts, faces = model.mesh(RES)
    with pytest.raises(InputError, match="one finite value per vertex"):
        write_mesh((verts, faces), tmp_path / "a.ply", scalars={"h": verts[:-1, 2]})
    with pytest.raises(InputError, match="plain identifier"):
        write_mesh((verts, faces), tmp_path / "a.ply", scalars={"wall thickness": verts[:, 2]})
    with pytest.raises(InputError, match="index vertices"):
        write_mesh((verts, faces + 1), tmp_path / "a.ply")
    with pytest.raises(InputError, match=r"\(V, 3\)"):
        write_mesh((verts[:, :2], faces), tmp_path / "a.ply")


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path: Path) -> None:
    target = tmp_path / "keep.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"), atomic_open(target) as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
    with atomic_open(target) as fh:
        fh.write("new")
    assert target.read_text() == "new"


def test_unwritable_target_raises_output_error(model: ModelBase, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="cannot create the folder"):
        write_mesh(model, blocker / "sub" / "a.stl", res=RES)


def test_stl_records_equal_trimeshs_own_export(model: ModelBase, tmp_path: Path) -> None:
    """The numpy binary STL writer against trimesh's: same faces, vertices and normals."""
    verts, faces = model.mesh(RES)
    ours = write_mesh((verts, faces), tmp_path / "ours.stl").read_bytes()
    theirs = trimesh.Trimesh(verts, faces, process=False).export(file_type="stl")
    assert len(ours) == len(theirs) == 84 + 50 * len(faces)
    rec = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    a, b = np.frombuffer(ours[84:], rec), np.frombuffer(theirs[84:], rec)
    assert ours[80:84] == theirs[80:84]
    assert np.array_equal(a["v"], b["v"])
    assert np.allclose(a["n"], b["n"], atol=1e-6)
