"""Meshes from other tools are read as their vertices, sniffed by content, and fitted."""

from __future__ import annotations

import base64
import zlib
from pathlib import Path

import numpy as np
import pytest

import heartspline as hs
from heartspline.errors import ReaderError
from heartspline.io.mesh import read_mesh, write_mesh
from heartspline.io.read import sniff
from heartspline.phantom.meshes import lv_mesh


@pytest.fixture(scope="module")
def mesh():
    return lv_mesh(tilt_deg=20.0, axis=[1.0, 0.0, 0.0], centre=[5.0, 2.0, -3.0])


def _same_points(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return a.shape == b.shape and bool(np.abs(np.sort(a, 0) - np.sort(b, 0)).max() < tol)


def _vtp(path: Path, pts: np.ndarray, fmt: str) -> Path:
    """A VTK XML PolyData file with only points, ASCII or zlib-compressed base64."""
    if fmt == "ascii":
        data = " ".join(f"{x:.17g}" for x in pts.ravel())
        attrs, extra = 'format="ascii"', ""
    else:
        raw = pts.astype("<f8").tobytes()
        comp = zlib.compress(raw)
        header = np.array([1, len(raw), len(raw), len(comp)], "<u4").tobytes()
        data = (base64.b64encode(header) + base64.b64encode(comp)).decode()
        attrs, extra = 'format="binary"', ' compressor="vtkZLibDataCompressor"'
    path.write_text(
        f'<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
        f'byte_order="LittleEndian"{extra}>\n<PolyData><Piece NumberOfPoints="{len(pts)}" '
        f'NumberOfPolys="0"><Points><DataArray type="Float64" NumberOfComponents="3" '
        f'{attrs}>{data}</DataArray></Points></Piece></PolyData></VTKFile>\n')
    return path


@pytest.mark.parametrize("ext, tol", [("stl", 1e-5), ("obj", 1e-7), ("ply", 1e-5),
                                      ("vtp", 1e-12)])
def test_each_mesh_format_reads_back_its_vertices(tmp_path: Path, mesh, ext: str,
                                                  tol: float) -> None:
    p = tmp_path / f"lv.{ext}"
    write_mesh((mesh.vertices, mesh.faces), p)
    assert sniff(p) == ("pointcloud" if ext == "ply" else "mesh")
    pts = hs.read(p)
    assert _same_points(pts, mesh.vertices, tol)  # STL's per-face copies merged
    assert _same_points(read_mesh(p), mesh.vertices, tol)


def test_legacy_vtk_and_hand_written_vtp_variants(tmp_path: Path, mesh) -> None:
    meshio = pytest.importorskip("meshio")
    p = tmp_path / "lv.vtk"
    meshio.write(p, meshio.Mesh(mesh.vertices, [("triangle", mesh.faces)]))
    assert sniff(p) == "mesh" and _same_points(hs.read(p), mesh.vertices, 1e-12)
    for fmt in ("ascii", "zlib"):
        q = _vtp(tmp_path / f"lv_{fmt}.vtp", mesh.vertices, fmt)
        assert sniff(q) == "mesh" and _same_points(hs.read(q), mesh.vertices, 1e-12)


def test_a_mesh_file_is_fitted_to_its_exact_volume(tmp_path: Path, mesh) -> None:
    p = tmp_path / "lv.stl"
    write_mesh((mesh.vertices, mesh.faces), p)
    model = hs.fit_points(hs.read(p))
    assert abs(hs.measure(model)["volume_ml"] / mesh.truth["volume_ml"] - 1) < 1e-3


def test_empty_or_unreadable_meshes_are_reader_errors(tmp_path: Path) -> None:
    empty = tmp_path / "empty.obj"
    empty.write_text("# no vertices\n")
    with pytest.raises(ReaderError, match=r"no vertices|not a readable"):
        read_mesh(empty)
    broken = tmp_path / "broken.stl"
    broken.write_bytes(b"\x00" * 80 + np.array([10], "<u4").tobytes() + b"\x01" * 30)
    with pytest.raises(ReaderError, match=r"broken\.stl"):
        read_mesh(broken)
    vtp = tmp_path / "nopoints.vtp"
    vtp.write_text('<?xml version="1.0"?><VTKFile type="PolyData"><PolyData><Piece '
                   'NumberOfPoints="0"></Piece></PolyData></VTKFile>')
    with pytest.raises(ReaderError, match="no Points array"):
        hs.read(vtp)
    off = tmp_path / "x.off"
    off.write_text("OFF\n0 0 0\n")
    with pytest.raises(ReaderError, match="unknown mesh type"):
        read_mesh(off)
    with pytest.raises(ReaderError, match="no such file"):
        read_mesh(tmp_path / "missing.stl")
