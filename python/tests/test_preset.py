"""Presets from Python: the engine's parser and checks, attribute access, atomic saves."""

from __future__ import annotations

import pytest

import cairn
from conftest import PRESETS


def test_load_round_trips_through_ron_and_dicts():
    p = cairn.Preset.load(PRESETS / "mars_mastcam.ron")
    assert cairn.Preset.from_ron(p.to_ron()) == p
    assert cairn.Preset.from_dict(p.to_dict()) == p
    # The default is presets/default.ron (the instance stage on); a file's missing fields take
    # the engine's field values (the stage off).
    assert cairn.Preset() == cairn.Preset.load(PRESETS / "default.ron")
    assert cairn.Preset().to_dict()["instances"]["enabled"]
    assert not cairn.Preset.from_ron("()").to_dict()["instances"]["enabled"]


def test_attribute_access_reads_every_section():
    p = cairn.Preset.load(PRESETS / "rudinac.ron")
    assert p.model == "Rudinac"
    assert p.rudinac.w_i == pytest.approx(p.to_dict()["rudinac"]["w_i"])
    assert isinstance(p.equalise, bool)
    assert set(dir(p)) >= {"model", "rudinac", "stereo", "hazard", "track"}
    assert p.stereo.to_dict() == p.to_dict()["stereo"]


def test_replace_changes_and_checks():
    p = cairn.Preset.load(PRESETS / "rudinac.ron")
    q = p.replace({"rudinac.w_i": 0.75, "equalise": not p.equalise})
    assert q.rudinac.w_i == 0.75 and q.equalise != p.equalise
    assert p.rudinac.w_i != 0.75  # the original is left as it was
    with pytest.raises(cairn.CairnError, match="w_i"):
        p.replace({"rudinac.w_i": -0.5})


def test_save_is_atomic_and_never_overwrites_silently(tmp_path):
    p = cairn.Preset.load(PRESETS / "rudinac.ron")
    target = tmp_path / "mine.ron"
    p.save(target)
    assert cairn.Preset.load(target) == p
    q = p.replace({"rudinac.w_i": 0.9})
    with pytest.raises(cairn.CairnError, match="exists"):
        q.save(target)
    assert cairn.Preset.load(target) == p
    q.save(target, overwrite=True)
    assert cairn.Preset.load(target) == q
    assert sorted(f.name for f in tmp_path.iterdir()) == ["mine.ron"]


def test_a_detector_keeps_its_preset():
    p = cairn.Preset.load(PRESETS / "itti.ron")
    d = cairn.Detector(p)
    assert d.preset == p
    assert "itti" in repr(d)
