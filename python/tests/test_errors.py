"""Bad input raises CairnError (a ValueError) with a clear one-line message, never a crash."""

from __future__ import annotations

import numpy as np
import pytest

import cairn
from conftest import PRESETS, SEQUENCE


@pytest.fixture(scope="module")
def det():
    return cairn.Detector()


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((20, 20, 3), np.float64), "dtype float64 is not supported"),
        (np.zeros((20, 20, 3), np.int32), "dtype int32 is not supported"),
        (np.zeros((20, 20, 2), np.uint8), r"shape \[20, 20, 2\] is not an image"),
        (np.zeros((2, 20, 20, 3), np.uint8), "is not an image"),
        (np.zeros(20, np.uint8), "is not an image"),
        (np.zeros((0, 20, 3), np.uint8), "the image is empty"),
        (np.zeros((40, 40, 3), np.uint8)[:, ::2], "not C-contiguous"),
        (np.asfortranarray(np.zeros((40, 30, 3), np.uint8)), "not C-contiguous"),
        (np.full((20, 20, 3), np.nan, np.float32), "1200 of 1200 values are NaN or infinite"),
        (np.full((20, 20), 2.0, np.float32), r"outside \[0, 1\]"),
        ([[0, 1], [2, 3]], "expected a numpy array, got list"),
        ("image.png", "expected a numpy array, got str"),
    ],
)
def test_bad_arrays_raise_cairn_error(det, image, message):
    with pytest.raises(cairn.CairnError, match=message) as e:
        det.detect(image)
    assert isinstance(e.value, ValueError)
    assert "\n" not in str(e.value)


def test_tiny_and_huge_images(det):
    assert det.detect(np.zeros((1, 1), np.uint8))["hazards"] == []
    assert det.detect(np.zeros((3, 500, 3), np.uint8))["width"] == 500
    with pytest.raises(cairn.CairnError, match="over the limit"):
        det.detect(np.lib.stride_tricks.as_strided(np.zeros(1, np.uint8), (20000, 20000), (0, 0)))


def test_bad_presets_name_the_file_and_the_field(tmp_path):
    bad = tmp_path / "bad.ron"
    bad.write_text("(model: Rudinac, rudinac: (w_i: -1.0))")
    with pytest.raises(cairn.CairnError, match=r"bad.ron.*w_i must be a finite number >= 0"):
        cairn.Preset.load(bad)
    with pytest.raises(cairn.CairnError, match="<string>:1:9: Unexpected variant named `Bogus`"):
        cairn.Preset.from_ron("(model: Bogus)")
    with pytest.raises(cairn.CairnError, match="cannot read preset"):
        cairn.Preset.load(tmp_path / "missing.ron")
    p = cairn.Preset.load(PRESETS / "rudinac.ron")
    with pytest.raises(cairn.CairnError, match="no field `rudinac.w_q`"):
        p.replace({"rudinac.w_q": 1.0})
    with pytest.raises(cairn.CairnError, match="rudinac.w_i"):
        p.replace({"rudinac.w_i": "a lot"})
    with pytest.raises(AttributeError, match="no field `nonsense`"):
        _ = p.nonsense


def test_bad_stereo_input(det):
    rig = cairn.Rig.load(SEQUENCE / "rig.ron")
    left = cairn.load_image(SEQUENCE / "left" / "0000.jpg")
    with pytest.raises(cairn.CairnError, match="the right image is 320x480 but the left is 640x480"):
        det.detect_pair(left, np.ascontiguousarray(left[:, :320]), rig)
    small = np.ascontiguousarray(left[:240, :320])
    with pytest.raises(cairn.CairnError, match="rig"):
        det.detect_pair(small, small, rig)
    with pytest.raises(cairn.CairnError, match="pose: expected"):
        det.detect_pair(left, left, rig, pose=(1, 2))
    with pytest.raises(cairn.CairnError, match="pose: .*quaternion"):
        det.detect_pair(left, left, rig, pose=((0, 0, 0), (0, 0, 0, 0)))
    with pytest.raises(cairn.CairnError, match="disparity: expected an H×W float32"):
        det.detect_pair(left, left, rig, disparity=np.zeros((480, 640), np.float64))
    with pytest.raises(cairn.CairnError, match="the disparity map is 10x10"):
        det.detect_pair(left, left, rig, disparity=np.zeros((10, 10), np.float32))
    with pytest.raises(cairn.CairnError, match="rig.ron"):
        cairn.Rig.from_ron("(width: 0)", "rig.ron")


def test_bad_files(det, tmp_path):
    cut = tmp_path / "cut.jpg"
    cut.write_bytes((SEQUENCE / "left" / "0000.jpg").read_bytes()[:4000])
    with pytest.raises(cairn.CairnError, match="cut.jpg: damaged image"):
        det.detect_file(cut)
    assert det.detect_file(cut, accept_damaged=True)["damaged"]["rows_from"] < 480
    with pytest.raises(cairn.CairnError, match="missing.png: cannot read"):
        cairn.load_image(tmp_path / "missing.png")
    with pytest.raises(cairn.CairnError, match="x.png: not a readable image"):
        cairn.decode_image(b"not an image", "x.png")
    with pytest.raises(cairn.CairnError, match="maps: no map called 'sky'"):
        det.detect(np.zeros((8, 8), np.uint8), maps=["sky"])


def test_a_run_over_bad_frames_warns_and_goes_on(tmp_path):
    folder = tmp_path / "imgs"
    folder.mkdir()
    (folder / "a.jpg").write_bytes((SEQUENCE / "left" / "0000.jpg").read_bytes())
    (folder / "b.jpg").write_bytes(b"garbage")
    with pytest.warns(cairn.CairnWarning, match="skipped frame 1: .*b.jpg"):
        records = cairn.run(folder)
    assert [r["image"] for r in records] == ["a.jpg"]
    (folder / "a.jpg").unlink()
    with pytest.raises(cairn.CairnError, match="every one of its 1 frames failed"), pytest.warns(cairn.CairnWarning):
        cairn.run(folder)
    with pytest.raises(cairn.CairnError, match="nowhere"):
        cairn.run(tmp_path / "nowhere")
