"""Label maps of the LV phantom on thick slices (open basal ring, an RV), and small maps
built by hand: anatomy-based identification, refusals, per-slice contours."""

from __future__ import annotations

import numpy as np
import pytest

from heartspline.errors import InputError
from heartspline.imaging import Volume, extract_label_structures, extract_labels, identify_labels
from heartspline.imaging.labels import check_labels
from heartspline.imaging.readers import read_labelmap
from heartspline.phantom.lv import lv_phantom

WRONG = {"acdc": "ukbb", "ukbb": "acdc"}


@pytest.fixture(scope="module", params=["acdc", "ukbb"])
def thick(request) -> tuple[str, Volume]:
    """ED phantom on 10 mm slices, myocardium open over 90 deg of the basal slice, an RV."""
    ph = lv_phantom("ed", spacing=(10.0, 1.4, 1.4), convention=request.param, rv=True,
                    open_base_deg=90.0, blur_mm=0.0)
    assert ph.labels is not None and ph.truth["open_base"]["voxels_cleared"] > 100
    return request.param, ph.labels


def test_thick_map_labels_identified_with_the_rv(thick) -> None:
    _, lab = thick
    found = identify_labels(Volume(lab.data, lab.affine))
    assert found.mapping == lab.labels                   # endo, myo and rv
    assert found.report["enclosed"][f"{lab.labels['endo']} in {lab.labels['myo']}"] >= 0.85
    assert found.report["touching"][f"{lab.labels['rv']}-{lab.labels['myo']}"] > 0.1


def test_thick_map_wrong_preset_refused(thick) -> None:
    conv, lab = thick
    raw = Volume(lab.data, lab.affine, meta={"source": "phantom"})
    with pytest.raises(InputError, match=f"preset '{WRONG[conv]}'.*matches is labels='{conv}'"):
        read_labelmap(raw, WRONG[conv])
    assert read_labelmap(raw, conv).labels == lab.labels


def test_thick_map_every_slice_and_the_open_ring(thick) -> None:
    _, lab = thick
    stacks = extract_label_structures(Volume(lab.data, lab.affine))
    values = {"endo": [lab.labels["endo"]], "epi": [lab.labels["endo"], lab.labels["myo"]]}
    for kind, st in stacks.items():
        m = st.meta
        holding = np.isin(lab.data, values[kind]).any(axis=(1, 2))
        assert m["method"] == "slices" and st.n_slices == int(holding.sum())
        assert abs(m["slab_volume_ml"] / m["voxel_volume_ml"] - 1.0) < 0.01  # -0.06/-0.03 %
    # the basal slice holds cavity where the ring is open: the epicardial outline there
    # is the cavity's, so its area equals (cavity + remaining myocardium) pixels
    base = int(np.flatnonzero(np.isin(lab.data, values["epi"]).any(axis=(1, 2)))[-1])
    px = lab.spacing[1] * lab.spacing[2]
    pixels = np.count_nonzero(np.isin(lab.data[base], values["epi"])) * px
    assert stacks["epi"].meta["slice_areas_mm2"][-1] == pytest.approx(pixels, rel=0.01)


def test_dense_map_keeps_the_ray_method() -> None:
    ph = lv_phantom("ed")                                # 1.5 x 0.8 x 0.8 mm
    assert ph.labels is not None
    assert extract_labels(ph.labels, "endo").meta["method"] == "rays"
    assert extract_labels(ph.labels, "endo", method="slices").meta["method"] == "slices"


def _two_blobs() -> Volume:
    """Labels 1 and 2 side by side, touching, neither enclosed."""
    data = np.zeros((4, 20, 30), dtype=np.uint8)
    data[:, 5:15, 3:13] = 1
    data[:, 5:15, 13:25] = 2
    return Volume.from_spacing(data, (8.0, 1.5, 1.5))


def test_undecidable_labels_say_what_was_found_and_what_to_try() -> None:
    with pytest.raises(InputError, match=r"labels 1 \(400 voxels\), 2 \(480 voxels\).*"
                                         r"--labels acdc.*--labels ukbb.*endo=3,myo=2"):
        identify_labels(_two_blobs())
    rep = check_labels(_two_blobs(), {"endo": 1, "myo": 2})
    assert rep["agrees"] is None                          # a given mapping is then trusted


def test_single_structure_is_outer_and_extracts_with_no_options() -> None:
    z, y, x = np.mgrid[:12, :40, :40]
    ball = ((z - 5.5) * 4.0) ** 2 + ((y - 20) * 1.5) ** 2 + ((x - 20) * 1.5) ** 2 < 20.0 ** 2
    vol = Volume.from_spacing(ball.astype(np.uint8) * 5, (4.0, 1.5, 1.5))
    assert identify_labels(vol).mapping == {"outer": 5}
    st = extract_label_structures(vol)["outer"]
    assert st.n_slices == int(ball.any(axis=(1, 2)).sum())
    assert abs(st.meta["slab_volume_ml"] / st.meta["voxel_volume_ml"] - 1.0) < 0.01


def test_noise_pieces_and_tiny_slices_are_recorded() -> None:
    data = np.zeros((6, 30, 30), dtype=np.uint8)
    data[1:5, 8:22, 8:22] = 1
    data[3, 8:10, 3:8] = 1                                # an arm on slice 3 ...
    data[2, 8:10, 3:5] = 1                                # ... holds a 4-pixel piece on 2
    data[2, 25:27, 25:27] = 1                             # detached in 3-D: not the LV
    data[5, 15, 15] = 1                                   # one pixel on slice 5, touching 4
    vol = Volume.from_spacing(data, (8.0, 1.0, 1.0))
    m = extract_labels(vol, "outer").meta
    assert len(m["heights_mm"]) == 4
    assert [p["pixels"] for p in m["dropped_pieces"]] == [4]
    assert m["components_removed_ml"] == pytest.approx(4 * 8.0 / 1000.0)
    assert len(m["dropped_slices"]) == 1 and "fewer than min_pixels" in \
        m["dropped_slices"][0]["reason"]
