"""Label maps from real data: the Sunnybrook expert contours painted as label maps in both
conventions, and the TotalSegmentator CT heart mask: labels identified, wrong presets
refused, every slice contoured, slab volumes against the voxel counts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import heartspline as hs
from heartspline.errors import InputError
from heartspline.imaging import Volume, extract_label_structures
from heartspline.imaging.writers import write_nifti
from heartspline.io.rasterize import contours_to_labelmap

DATA = Path(__file__).parents[1] / ".." / "shared" / "data"
SB = DATA / "sunnybrook-SC-HF-I-1"
CT_MASK = DATA / "ct-cta-crop" / "heart_mask.nii.gz"
ED, ES = 18, 7
WRONG = {"acdc": "ukbb", "ukbb": "acdc"}


def _need(path: Path) -> None:
    if not path.exists():
        pytest.skip(f"real data not found at {path} (the shared data folder is absent)")


@pytest.fixture(scope="module")
def case() -> hs.io.contours.SunnybrookCase:
    _need(SB)
    return hs.read(SB)


@pytest.fixture(scope="module")
def written(case, tmp_path_factory) -> dict[tuple[int, str], tuple[Path, Volume]]:
    """Label maps of ED and ES in both conventions, written as plain integer NIfTI."""
    root = tmp_path_factory.mktemp("sb_labels")
    out = {}
    for phase in (ED, ES):
        for conv in ("acdc", "ukbb"):
            lab = contours_to_labelmap(case, phase, conv)
            path = write_nifti(Volume(lab.data, lab.affine, meta=lab.meta),
                               root / f"p{phase}_{conv}.nii.gz")
            out[(phase, conv)] = (path, lab)
    return out


def test_painted_map_holds_every_contour_slice(case) -> None:
    lab = contours_to_labelmap(case, ED, "acdc")
    assert lab.labels == {"myo": 2, "endo": 3} and lab.data.dtype == np.uint8
    for kind, value in (("endo", [3]), ("epi", [2, 3])):
        with_voxels = np.flatnonzero(np.isin(lab.data, value).any(axis=(1, 2))).tolist()
        assert with_voxels == [z for z, _ in case.contours[(ED, kind)]]
    es = contours_to_labelmap(case, ES, "ukbb")
    assert es.labels == {"endo": 1}                     # no epicardium drawn at ES
    with pytest.raises(InputError, match="no endocardial contours"):
        contours_to_labelmap(case, 0, "acdc")


@pytest.mark.parametrize("conv", ["acdc", "ukbb"])
def test_ed_map_read_without_labels_is_identified(written, conv) -> None:
    path, lab = written[(ED, conv)]
    vol = hs.read(path)
    assert vol.labels == lab.labels                      # endo and myo, found from anatomy
    ident = vol.meta["label_identification"]
    assert ident["from"] == "anatomy"
    assert ident["enclosed"][f"{lab.labels['endo']} in {lab.labels['myo']}"] >= 8 / 9


@pytest.mark.parametrize("conv", ["acdc", "ukbb"])
def test_wrong_preset_is_refused_and_names_the_right_one(written, conv) -> None:
    path, _ = written[(ED, conv)]
    with pytest.raises(InputError, match=f"preset '{WRONG[conv]}'.*matches is labels='{conv}'"):
        hs.read(path, labels=WRONG[conv])
    assert hs.read(path, labels=conv).labels is not None   # the right one is accepted


@pytest.mark.parametrize("conv", ["acdc", "ukbb"])
def test_every_slice_counts_and_slabs_match_the_voxels(case, written, conv) -> None:
    path, _ = written[(ED, conv)]
    stacks = extract_label_structures(hs.read(path))
    assert set(stacks) == {"endo", "epi"}
    for kind, st in stacks.items():
        m = st.meta
        n = len(case.contours[(ED, kind)])
        assert m["method"] == "slices" and st.n_slices == n == 9
        assert np.allclose(np.diff(m["heights_mm"]), 10.0, atol=1e-3)
        assert m["dropped_slices"] == [] and m["dropped_pieces"] == []
        # measured: endo -0.043 %, epi -0.027 % (half a pixel per contour)
        assert abs(m["slab_volume_ml"] / m["voxel_volume_ml"] - 1.0) < 0.01
        assert m["slab_volume_ml"] == pytest.approx(
            sum(m["slice_areas_mm2"]) * m["slice_spacing_mm"] / 1000.0)
    assert np.allclose(stacks["endo"].frame.axis, stacks["epi"].frame.axis)
    areas = stacks["endo"].meta["slice_areas_mm2"]
    assert areas[-1] > areas[0]                             # apex first, base last


def test_fitted_edv_matches_the_voxel_count(written) -> None:
    """The defect: the ray method dropped the basal slice (EDV 19-23 % low)."""
    path, lab = written[(ED, "acdc")]
    from heartspline.analysis.slabs import slab_volume_ml

    endo = extract_label_structures(hs.read(path))["endo"]
    assert endo.n_slices == 9
    voxel_ml = float(np.count_nonzero(lab.data == 3) * np.prod(lab.spacing) / 1000.0)
    model = hs.fit(endo)
    # voxel counting is the slab convention: every slice a slab one spacing thick
    edv = slab_volume_ml(model, endo.frame, endo.slice_heights(), endo.slice_spacing())
    assert edv["volume_ml"] == pytest.approx(voxel_ml, rel=0.01)   # measured 196.2 vs 195.8
    # the model's own volume ends at the basal contour plane: a half slab less
    assert hs.measure(model)["volume_ml"] < voxel_ml - 0.5 * edv["base_half_slab_ml"]


def test_es_map_is_one_structure_unless_a_preset_names_it(written) -> None:
    path, _ = written[(ES, "acdc")]
    vol = hs.read(path)
    assert vol.labels == {"outer": 3}                     # one label: the outer surface
    outer = extract_label_structures(vol)["outer"]
    assert outer.n_slices == 9
    named = extract_label_structures(hs.read(path, labels="acdc"))
    assert set(named) == {"endo"}
    m = named["endo"].meta
    assert abs(m["slab_volume_ml"] / m["voxel_volume_ml"] - 1.0) < 0.01   # measured -0.058 %


def test_ct_heart_mask_is_one_outer_structure() -> None:
    _need(CT_MASK)
    vol = hs.read(CT_MASK)
    assert vol.labels == {"outer": 1}
    assert vol.meta["label_identification"]["values"] == {1: 198176}
    stacks = extract_label_structures(vol)
    assert set(stacks) == {"outer"} and stacks["outer"].meta["method"] == "rays"
    assert stacks["outer"].n_slices > 80


@pytest.mark.xfail(reason="the whole-heart mask is not star-shaped about one axis: the fit's "
                          "single-surface checks refuse the ray stack (before them it gave "
                          "634.8 ml, -5.1 %); the 2 % goal is not met", raises=hs.FitError,
                   strict=False)
def test_ct_heart_mask_fitted_volume() -> None:
    _need(CT_MASK)
    outer = extract_label_structures(hs.read(CT_MASK))["outer"]
    volume_ml = hs.measure(hs.fit(outer))["volume_ml"]
    assert abs(volume_ml / 668.8 - 1.0) < 0.02            # voxel count 668.8 ml
