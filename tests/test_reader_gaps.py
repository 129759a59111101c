"""Mesh files checked against the memory budget before they are parsed; guide points
grouped by slice in one sort; biv-me frameID and weight validated at the reader.

The budget cases use sparse files (a 5 GB STL that takes no disk) or headers that lie,
and check that the refusal comes from the header: in milliseconds, with no allocation
of the size declared (tracemalloc).
"""

from __future__ import annotations

import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError, ReaderError
from heartspline.imaging.budget import memory_budget
from heartspline.io.contours import GuidePoints, read_guidepoints
from heartspline.io.mesh import read_mesh, write_mesh
from heartspline.io.pointcloud import read_pointcloud

_VTP = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
        'byte_order="LittleEndian">\n<PolyData>\n{pieces}</PolyData>\n</VTKFile>\n')
_PIECE = ('<Piece NumberOfPoints="{n}" NumberOfPolys="0">\n<Points><DataArray '
          'type="Float32" NumberOfComponents="3" format="ascii">{xyz}</DataArray></Points>\n'
          '</Piece>\n')


def _refused_from_header(path: Path, match: str, budget: str | None = None,
                         error: type[Exception] = InputError) -> None:
    """``read_mesh(path)`` raises before parsing, allocating far less than the file declares.

    (How fast it refuses is measured in ``bench/readers_bench.py``, not asserted here.)
    """
    tracemalloc.start()
    try:
        with memory_budget(budget), pytest.raises(error, match=match):
            read_mesh(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20, peak


def test_a_binary_stl_is_refused_by_the_triangle_count_in_its_header(tmp_path: Path) -> None:
    p = tmp_path / "huge.stl"
    with open(p, "wb") as fh:  # 10^8 triangles: a 5 GB file, sparse (no disk used)
        fh.write(b"\0" * 80 + struct.pack("<I", 10**8))
        fh.truncate(84 + 50 * 10**8)
    _refused_from_header(p, r"binary STL triangles \(3 vertices each\): the header gives "
                            r"100000000 x 3 x 3 = 900,000,000 values, which need 20.1 GiB")


def test_a_binary_stl_shorter_than_its_header_says_is_truncated(tmp_path: Path) -> None:
    p = tmp_path / "short.stl"
    p.write_bytes(b"\0" * 80 + struct.pack("<I", 10**8))
    _refused_from_header(p, "the binary STL header declares 100,000,000 triangles "
                            r"\(84 \+ 50 x 100,000,000 = 5,000,000,084 bytes\) but the file "
                            "has 84 bytes", error=ReaderError)


def test_a_real_stl_within_the_budget_still_reads(tmp_path: Path) -> None:
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2, radius=20.0)
    p = write_mesh((mesh.vertices, mesh.faces), tmp_path / "ball.stl")
    assert read_mesh(p).shape == (len(mesh.vertices), 3)
    with memory_budget("64K"), pytest.raises(InputError, match="the header gives 320 x 3 x 3"):
        read_mesh(p)  # 320 triangles x 9 float64 x 3 copies = 67.5 KiB


def test_a_text_stl_and_an_obj_are_bounded_by_their_size(tmp_path: Path) -> None:
    obj = tmp_path / "huge.obj"
    with open(obj, "wb") as fh:
        fh.write(b"v 0 0 0\n")
        fh.truncate(2 * 10**9)
    _refused_from_header(obj, r"text OBJ vertices: its size \(2,000,000,000 bytes\) bounds "
                              "them at 250000000 x 3")
    stl = tmp_path / "text.stl"
    stl.write_text("solid x\n" + "facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n"
                   "  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n" * 200 + "endsolid x\n")
    _refused_from_header(stl, "text STL vertices: its size", budget="16K")


def test_vtp_pieces_are_counted_across_read_chunks(tmp_path: Path) -> None:
    """Two pieces, the second after 1.5 MiB of ASCII points: both counted, once."""
    big = " ".join(["0 0 0"] * (1_572_864 // 6))
    p = tmp_path / "two.vtp"
    p.write_text(_VTP.format(pieces=_PIECE.format(n=1_572_864 // 6, xyz=big)
                 + _PIECE.format(n=800_000_000, xyz="1 1 1")))
    _refused_from_header(p, r"VTP points: the header gives 800262144 x 3")


def test_vtp_and_vtk_are_refused_by_their_declared_point_counts(tmp_path: Path) -> None:
    vtp = tmp_path / "huge.vtp"
    vtp.write_text(_VTP.format(pieces=_PIECE.format(n=10**9, xyz="0 0 0")))
    _refused_from_header(vtp, "VTP points: the header gives 1000000000 x 3")
    vtk = tmp_path / "huge.vtk"
    vtk.write_text("# vtk DataFile Version 4.2\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                   "POINTS 1000000000 float\n0 0 0\n")
    _refused_from_header(vtk, "VTK points: the header gives 1000000000 x 3")
    grid = tmp_path / "grid.vtk"
    grid.write_text("# vtk DataFile Version 4.2\nx\nASCII\nDATASET STRUCTURED_POINTS\n"
                    "DIMENSIONS 2000 2000 2000\nSPACING 1 1 1\nORIGIN 0 0 0\n")
    _refused_from_header(grid, "VTK points: the header gives 8000000000 x 3")


def test_a_vtk_meshio_cannot_read_is_a_reader_error_not_an_exit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """meshio prints and calls sys.exit(1) on POLYDATA: a ReaderError with its words."""
    p = tmp_path / "poly.vtk"
    p.write_text("# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n"
                 "0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n")
    with pytest.raises(ReaderError, match=r"not a readable VTK mesh \(Only VTK .*not "
                                          r"POLYDATA"):
        read_mesh(p)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_a_ply_is_refused_by_its_declared_faces(tmp_path: Path) -> None:
    p = tmp_path / "faces.ply"
    p.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                  b"property float x\nproperty float y\nproperty float z\n"
                  b"element face 2000000000\nproperty list uchar int vertex_indices\n"
                  b"end_header\n" + b"\0" * 36)
    for reader in (read_mesh, read_pointcloud):
        with pytest.raises(InputError, match="PLY faces: the header gives 2000000000 x 3"):
            reader(p)


# -- guide points ----------------------------------------------------------------------------
def _ring_points(n_ids: int, per: int, seed: int = 0) -> GuidePoints:
    """Rings of ``per`` points on ``n_ids`` slices, the rows shuffled."""
    rng = np.random.default_rng(seed)
    sid = rng.permutation(np.repeat(np.arange(n_ids) * 3 + 7, per))
    ang = rng.uniform(0, 2 * np.pi, len(sid))
    pts = np.column_stack([20 * np.cos(ang), 20 * np.sin(ang), 0.5 * sid])
    return GuidePoints(pts, np.array(["SAX_LV_ENDOCARDIAL"] * len(sid)), sid.astype(np.intp),
                       np.ones(len(sid)))


def test_stack_groups_slices_like_one_mask_per_id() -> None:
    gp = _ring_points(40, 25)
    st = gp.stack()
    by_mask = {int(i): gp.points[gp.slice_id == i] for i in np.unique(gp.slice_id)}
    for j, sid in enumerate(st.meta["slice_ids"]):
        rows = st.points[st.slice_index == j]
        assert np.array_equal(rows, by_mask[sid])  # same points, in file order


def test_stack_of_many_slice_ids_keeps_every_slice_in_order() -> None:
    """4,000 slice ids (one mask per id took 13 s at 16,000: the time is in
    ``bench/readers_bench.py``): every id is a slice, apex first, its points in file order."""
    gp = _ring_points(4000, 20, seed=1)
    st = gp.stack()
    assert len(st.meta["slice_ids"]) == 4000 == st.n_slices
    assert sorted(st.meta["slice_ids"]) == sorted(np.unique(gp.slice_id).tolist())
    assert np.all(np.diff(st.slice_heights()) > 0)


@pytest.mark.parametrize(("value", "shown"), [("inf", "'inf'"), ("nan", "'nan'"),
                                              ("2.5", "'2.5'"), ("1e300", "'1e300'")])
def test_guide_point_frame_id_must_be_a_whole_number(tmp_path: Path, value: str,
                                                     shown: str) -> None:
    p = tmp_path / "GPFile_000.txt"
    p.write_text("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
                 "1\t2\t3\tSAX_LV_ENDOCARDIAL\t4\t1\t0\n"
                 f"1\t2\t3\tSAX_LV_ENDOCARDIAL\t{value}\t1\t0\n")
    with pytest.raises(ReaderError, match=f"frameID of row 3 is {shown}; expected a whole "
                                          "slice number"):
        read_guidepoints(p)


def test_guide_point_weight_must_be_finite(tmp_path: Path) -> None:
    p = tmp_path / "GPFile_000.txt"
    p.write_text("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
                 "1\t2\t3\tSAX_LV_ENDOCARDIAL\t4\tnan\t0\n")
    with pytest.raises(ReaderError, match="weight of row 2 is 'nan'; expected a finite"):
        read_guidepoints(p)
