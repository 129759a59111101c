"""Contour CSV, guide points, point clouds, label maps and the read() dispatcher."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from heartspline.errors import InputError
from heartspline.geometry import ContourStack
from heartspline.imaging.readers import read_labelmap
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_dicom_series, write_nifti
from heartspline.io import read
from heartspline.io.contours import read_contour_csv, read_guidepoints
from heartspline.io.pointcloud import read_pointcloud
from heartspline.io.read import sniff

PTS = np.random.default_rng(4).normal(0.0, 20.0, (50, 3))


def test_contour_csv_groups_slices_and_picks_a_label(tmp_path):
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    lines = ["x,y,z,slice,label"]
    for s in (2, 0, 1):
        for a in ang:
            lines.append(f"{10 * np.cos(a)},{10 * np.sin(a)},{5.0 * s},{s},endo")
            lines.append(f"{15 * np.cos(a)},{15 * np.sin(a)},{5.0 * s},{s},epi")
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    st = read(tmp_path / "c.csv", label="epi")
    assert isinstance(st, ContourStack) and st.label == "epi" and st.n_slices == 3
    np.testing.assert_allclose(np.linalg.norm(st.points[:, :2], axis=1), 15.0)
    np.testing.assert_allclose(st.slice_points(2)[:, 2], 10.0)
    np.testing.assert_allclose(st.frame.axis, [0, 0, 1], atol=1e-12)


def test_contour_csv_without_slice_column_groups_by_z(tmp_path):
    (tmp_path / "c.csv").write_text("x,y,z,label\n0,0,1,a\n1,0,1,a\n0,1,3,a\n1,1,3,a\n")
    st = read_contour_csv(tmp_path / "c.csv")
    np.testing.assert_array_equal(st.slice_index, [0, 0, 1, 1])


def test_guide_points_columns_and_accessors(tmp_path):
    text = ("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
            "1.0\t2.0\t3.0\tSAX_LV_ENDOCARDIAL\t2\t1.0\t0\n"
            "4.0\t5.0\t6.0\tAPEX_POINT\t7\t0.5\t0\n")
    (tmp_path / "GPFile_012.txt").write_text(text)
    gp = read(tmp_path / "GPFile_012.txt")
    assert gp.time_frame == 12 and gp.types == ["APEX_POINT", "SAX_LV_ENDOCARDIAL"]
    np.testing.assert_allclose(gp.apex, [4, 5, 6])
    np.testing.assert_array_equal(gp.slice_id, [2, 7])
    np.testing.assert_allclose(gp.weight, [1.0, 0.5])
    assert gp.meta["reader"] == read_guidepoints(tmp_path / "GPFile_012.txt").meta["reader"]


def test_a_folder_of_guide_point_files_is_a_cine_by_frame(tmp_path):
    from heartspline.errors import ReaderError
    from heartspline.io.contours import GuidePointCine

    text = ("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
            "1.0\t2.0\t3.0\tSAX_LV_ENDOCARDIAL\t2\t1.0\t0\n")
    for t in (3, 0, 12):
        (tmp_path / f"GPFile_{t:03d}.txt").write_text(text)
    (tmp_path / "SliceInfoFile.txt").write_text("not guide points\n")
    cine = read(tmp_path)
    assert isinstance(cine, GuidePointCine) and cine.phases() == [0, 3, 12]
    assert cine.frames[12].meta["source"].endswith("GPFile_012.txt")
    (tmp_path / "GPFile_12.txt").write_text(text)              # frame 12 twice
    with pytest.raises(ReaderError, match="frame 12 has a second file"):
        read(tmp_path)
    one = tmp_path / "one"
    one.mkdir()
    (one / "GPFile_000.txt").write_text(text)                  # one file: no cine
    assert not isinstance(read(one / "GPFile_000.txt"), GuidePointCine)
    with pytest.raises(ReaderError, match="cannot tell"):
        read(one)


@pytest.mark.parametrize("encoding", ["ascii", "binary_little_endian"])
def test_ply_point_cloud_ascii_and_binary(tmp_path, encoding):
    pc = trimesh.PointCloud(PTS)
    (tmp_path / "p.ply").write_bytes(pc.export(file_type="ply", encoding=encoding))
    np.testing.assert_allclose(read(tmp_path / "p.ply"), PTS, rtol=1e-6, atol=1e-5)


def test_ply_mesh_gives_its_vertices(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=7.0)
    mesh.export(tmp_path / "m.ply")
    pts = read_pointcloud(tmp_path / "m.ply")
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 7.0, rtol=1e-6)


def test_text_and_npy_point_clouds(tmp_path):
    np.savetxt(tmp_path / "p.xyz", np.column_stack([PTS, np.ones(50)]))  # x y z + extra column
    np.savetxt(tmp_path / "p.csv", PTS[:, [2, 0, 1]], delimiter=",", header="z,x,y",
               comments="")
    np.savetxt(tmp_path / "q.csv", PTS, delimiter=",")
    np.save(tmp_path / "p.npy", PTS)
    for name in ("p.xyz", "p.csv", "q.csv", "p.npy"):
        assert sniff(tmp_path / name) == "pointcloud"
        np.testing.assert_allclose(read(tmp_path / name), PTS, rtol=1e-12, atol=1e-12)


def test_label_map_presets_and_mapping_string(tmp_path):
    data = np.zeros((3, 5, 5), dtype=np.uint8)
    data[1, 1:4, 1:4], data[1, 2, 2], data[2, 0, 0] = 2, 3, 1
    path = write_nifti(Volume(data), tmp_path / "seg.nii.gz")
    acdc = read(path, labels="acdc")
    assert acdc.labels == {"rv": 1, "myo": 2, "endo": 3}
    assert int(acdc.mask("endo").sum()) == 1 and int(acdc.mask("myo").sum()) == 8
    # label 3 lies inside label 2: the UK Biobank preset (endo=1) contradicts the anatomy
    with pytest.raises(InputError, match=r"preset 'ukbb' says endo=1.*matches is labels='acdc'"):
        read_labelmap(path, "ukbb")
    custom = read_labelmap(Volume(data.astype(float)), "cavity=3, wall=2")
    assert custom.labels == {"cavity": 3, "wall": 2} and custom.data.dtype.kind == "i"
    plain = read(path)              # without labels= the anatomy names them (1 is unplaced)
    assert plain.labels == {"endo": 3, "myo": 2}
    assert plain.meta["label_identification"]["from"] == "anatomy"
    write_dicom_series(Volume(data), tmp_path / "segdcm", rescale=False)
    from_dicom = read(tmp_path / "segdcm", labels="endo=3,myo=2")
    assert from_dicom.labels == {"endo": 3, "myo": 2}
    np.testing.assert_array_equal(from_dicom.mask("myo"), data == 2)


def test_read_dispatches_volume_formats_by_content_not_name(tmp_path):
    data = np.arange(60, dtype=np.float32).reshape(3, 4, 5)
    write_nifti(Volume(data), tmp_path / "v.nii.gz")
    (tmp_path / "v.nii.gz").rename(tmp_path / "scan.dat")   # magic bytes, not the name
    assert sniff(tmp_path / "scan.dat") == "nifti"
    np.testing.assert_array_equal(read(tmp_path / "scan.dat").data, data)
    np.testing.assert_array_equal(read(tmp_path / "scan.dat", format="nifti").data, data)
