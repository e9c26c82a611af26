"""The binding gives what `cairn run` gives: the same hazards, the same positions."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import cairn
from conftest import MASTCAM, PRESETS, SEQUENCE, untracked, without_timings


def close(a, b, tol=1e-6):
    """Records equal, floats to `tol`."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(close(a[k], b[k], tol) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and abs(a - b) <= tol
    return a == b


def mastcam_images():
    return sorted(MASTCAM.iterdir())


def test_detect_on_arrays_equals_the_cli_on_the_mastcam_images(mastcam_cli):
    det = cairn.Detector(cairn.Preset.load(PRESETS / "mars_mastcam.ron"))
    assert len(mastcam_cli) == 4
    for rec, path in zip(mastcam_cli, mastcam_images()):
        got = det.detect(cairn.load_image(path), name=path.name)
        assert got["hazards"], path
        got["frame"] = rec["frame"]
        assert close(untracked(got), untracked(rec)), path


def test_detect_file_equals_the_cli(mastcam_cli):
    det = cairn.Detector(cairn.Preset.load(PRESETS / "mars_mastcam.ron"))
    for rec, path in zip(mastcam_cli, mastcam_images()):
        from_path = det.detect_file(path)
        from_bytes = det.detect_file(path, data=path.read_bytes())
        for got in (from_path, from_bytes):
            got["frame"] = rec["frame"]
            assert close(untracked(got), untracked(rec)), path


def sequence_poses():
    with open(SEQUENCE / "poses.csv") as f:
        return {
            int(r["frame"]): ((float(r["x"]), float(r["y"]), float(r["z"])),
                              (float(r["qw"]), float(r["qx"]), float(r["qy"]), float(r["qz"])))
            for r in csv.DictReader(f)
        }


def test_detect_pair_equals_the_cli_on_the_demo_sequence(sequence_cli):
    det = cairn.Detector(cairn.Preset.load(PRESETS / "faster_hazcam.ron"))
    rig = cairn.Rig.load(SEQUENCE / "rig.ron")
    poses = sequence_poses()
    lefts = sorted((SEQUENCE / "left").iterdir())
    assert len(sequence_cli) == len(lefts) == 16
    placed = 0
    for i, (rec, left) in enumerate(zip(sequence_cli, lefts)):
        got = det.detect_pair(
            cairn.load_image(left),
            cairn.load_image(SEQUENCE / "right" / left.name),
            rig,
            pose=poses[i],
            disparity=cairn.load_disparity(SEQUENCE / "disparity" / (left.stem + ".png")),
            name=left.name,
        )
        got["frame"] = i
        assert close(untracked(got), untracked(rec)), left
        placed += sum(h["position_world_m"] is not None for h in got["hazards"])
    assert placed > 0


def test_run_equals_the_cli_with_tracking(sequence_cli, tmp_path):
    out = tmp_path / "seq.jsonl"
    records = cairn.run(SEQUENCE, cairn.Preset.load(PRESETS / "faster_hazcam.ron"), out=out, jobs=2)
    assert [without_timings(r) for r in records] == [without_timings(r) for r in sequence_cli]
    assert any(h["track_id"] is not None for r in records for h in r["hazards"])
    written = [json.loads(line) for line in out.read_text().splitlines()]
    assert [without_timings(r) for r in written] == [without_timings(r) for r in sequence_cli]
    with pytest.raises(cairn.CairnError, match="exists"):
        cairn.run(SEQUENCE, out=out)


def test_maps_have_the_frame_shape_and_documented_dtypes():
    det = cairn.Detector(cairn.Preset.load(PRESETS / "mars_mastcam.ron"))
    img = cairn.load_image(mastcam_images()[0])
    h, w = img.shape[:2]
    got = det.detect(img, maps=["saliency", "binary", "instances", "features", "disparity"])
    maps = got["maps"]
    assert maps["saliency"].shape == (h, w) and maps["saliency"].dtype == np.float32
    assert 0.0 <= maps["saliency"].min() and maps["saliency"].max() <= 1.0
    assert maps["binary"].shape == (h, w) and maps["binary"].dtype == np.uint8
    assert set(np.unique(maps["binary"])) <= {0, 1}
    assert maps["instances"].shape == (h, w) and maps["instances"].dtype == np.uint32
    assert maps["instances"].max() >= len(got["hazards"]) > 0
    assert maps["disparity"] is None  # mono: nothing matched
    assert maps["features"] and all(m.dtype == np.float32 and m.ndim == 2 for m in maps["features"].values())
    # The arrays own the engine's buffers: writable, and the next call does not touch them.
    before = maps["saliency"].copy()
    det.detect(np.ascontiguousarray(img[::-1]))
    assert np.array_equal(before, maps["saliency"])


def test_pair_maps_include_the_disparity():
    det = cairn.Detector(cairn.Preset.load(PRESETS / "faster_hazcam.ron"))
    rig = cairn.Rig.load(SEQUENCE / "rig.ron")
    left = cairn.load_image(SEQUENCE / "left" / "0000.jpg")
    right = cairn.load_image(SEQUENCE / "right" / "0000.jpg")
    got = det.detect_pair(left, right, rig, maps=["disparity", "height"])
    d = got["maps"]["disparity"]
    assert d.shape == left.shape[:2] and d.dtype == np.float32 and (d > 0).any()
    assert got["maps"]["height"].dtype == np.float32
    assert got["disparity_source"] in ("sgm_roi", "sgm_full")


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float32"])
def test_every_input_dtype_and_grey_give_the_same_hazards(dtype):
    det = cairn.Detector(cairn.Preset.load(PRESETS / "mars_mastcam.ron"))
    img8 = cairn.load_image(mastcam_images()[1])
    base = det.detect(img8)["hazards"]
    if dtype == "uint16":
        img = img8.astype(np.uint16) * 257
    elif dtype == "float32":
        img = img8.astype(np.float32) / 255.0
    else:
        img = img8
    got = det.detect(img)["hazards"]
    assert [h["bbox"] for h in got] == [h["bbox"] for h in base]
    grey = np.ascontiguousarray(img[..., 0])
    assert det.detect(grey)["width"] == img.shape[1]
    assert det.detect(np.ascontiguousarray(grey[..., None]))["hazards"] == det.detect(grey)["hazards"]
