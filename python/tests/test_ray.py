"""cairn.ray on a local Ray with two CPUs: the CLI's hazards, Parquet out, ranking, a lost worker."""

from __future__ import annotations

import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

import cairn

ray = pytest.importorskip("ray", reason="Ray is the optional extra: pip install 'cairn-hazards[ray]'")
import cairn.ray as cray  # noqa: E402
from conftest import MASTCAM, PRESETS  # noqa: E402


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    ctx = ray.data.DataContext.get_current()
    ctx.enable_progress_bars = False
    ctx.print_on_execution_start = False
    yield
    ray.shutdown()


def cli_hazards(records: list[dict]) -> pd.DataFrame:
    rows = []
    for r in records:
        for i, h in enumerate(r["hazards"]):
            rows.append((r["image"], i, h["status"], *h["bbox"], h["area_px"], h["saliency"], h.get("score")))
    return pd.DataFrame(rows, columns=["image", "index", "status", "bbox_x", "bbox_y", "bbox_w", "bbox_h",
                                       "area_px", "saliency", "score"])


def ray_hazards(hz: pd.DataFrame) -> pd.DataFrame:
    cols = ["image", "index", "status", "bbox_x", "bbox_y", "bbox_w", "bbox_h", "area_px", "saliency", "score"]
    return hz[cols].sort_values(["image", "index"]).reset_index(drop=True)


def test_ray_detect_gives_the_cli_hazards_and_writes_parquet(mastcam_cli, tmp_path):
    preset = cairn.Preset.load(PRESETS / "mars_mastcam.ron")
    out = tmp_path / "out"
    found = cray.detect(MASTCAM, preset, out=out)
    images, hazards = found.to_pandas()
    assert sorted(images["image"]) == sorted(r["image"] for r in mastcam_cli)
    assert images["error"].isna().all()
    expected = cli_hazards(mastcam_cli).sort_values(["image", "index"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(ray_hazards(hazards), expected, check_dtype=False)
    kept = {r["image"]: sum(h["status"] == "kept" for h in r["hazards"]) for r in mastcam_cli}
    assert dict(zip(images["image"], images["hazards"])) == kept
    # The Parquet tables read back as they were.
    back_images = pd.read_parquet(out / "images")
    back_hazards = pd.read_parquet(out / "hazards")
    assert len(back_images) == 4 and len(back_hazards) == len(expected)
    assert (back_images["saliency_max"] <= 1.0).all() and (back_images["salient_fraction"] > 0).all()
    with pytest.raises(cairn.CairnError, match="not empty"):
        cray.detect(MASTCAM, preset, out=out)


def test_rank_orders_images_by_a_score(mastcam_cli):
    found = cray.detect(MASTCAM, PRESETS / "mars_mastcam.ron")
    top = cray.rank(found, "hazards", top=2)
    counts = sorted((sum(h["status"] == "kept" for h in r["hazards"]) for r in mastcam_cli), reverse=True)
    assert list(top["score"]) == counts[:2]
    by_fn = cray.rank(found.images, lambda d: d.largest_area_px * d.saliency_p99, top=None)
    assert len(by_fn) == 4 and by_fn["score"].is_monotonic_decreasing
    with pytest.raises(cairn.CairnError, match="no score 'beauty'"):
        cray.rank(found, "beauty")


def test_a_dataset_of_arrays_and_bad_files(tmp_path):
    folder = tmp_path / "imgs"
    folder.mkdir()
    for p in sorted(MASTCAM.iterdir())[:2]:
        shutil.copy(p, folder / p.name)
    (folder / "broken.jpg").write_bytes(b"\xff\xd8 not really")
    found = cray.detect(folder)
    images = found.images.to_pandas().set_index("image")
    assert "broken.jpg: not a readable image" in images.loc["broken.jpg", "error"]
    assert images["error"].isna().sum() == 2
    assert "broken.jpg" not in set(cray.rank(found, "candidates")["image"])
    arrays = ray.data.from_items(
        [{"image": cairn.load_image(p), "path": str(p)} for p in sorted(folder.glob("1*.jpg"))]
    )
    from_arrays = cray.detect(arrays).images.to_pandas().set_index("image")
    assert dict(from_arrays["candidates"]) == dict(images["candidates"].drop("broken.jpg"))


def map_workers() -> list[int]:
    """The pids of Ray Data's map actors on this machine (their process titles say so)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            if b"MapWorker(MapBatches(_DetectBatch))" in cmd:
                pids.append(int(d.name))
    return pids


def test_a_worker_killed_mid_run_loses_no_image_and_duplicates_no_row(tmp_path):
    folder = tmp_path / "many"
    folder.mkdir()
    sources = sorted(MASTCAM.iterdir())
    for k in range(40):
        src = sources[k % len(sources)]
        shutil.copy(src, folder / f"{k:03d}_{src.name}")
    preset = cairn.Preset.load(PRESETS / "mars_mastcam.ron")
    clean = cray.detect(folder, preset).hazards.to_pandas()
    killed = []

    def kill_one():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            pids = map_workers()
            if pids:
                time.sleep(0.5)  # let it take a batch
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one)
    killer.start()
    found = cray.detect(folder, preset, batch_size=2)
    killer.join()
    assert killed, "no worker was found to kill"
    images = found.images.to_pandas()
    assert sorted(images["image"]) == sorted(p.name for p in folder.iterdir())
    assert images["path"].is_unique and images["error"].isna().all()
    hazards = found.hazards.to_pandas()
    key = ["image", "index"]
    assert not hazards.duplicated(key).any()
    pd.testing.assert_frame_equal(ray_hazards(hazards), ray_hazards(clean))
