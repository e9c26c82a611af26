"""ROS 2 bags: written by an independent writer (the `mcap` and `mcap-ros2-support` packages, in
python/examples/to_rosbag.py), read by `cairn run --input X.mcap`; and `--mcap-out` read back with
the `mcap` readers and the protobuf decoder."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import MASTCAM, PRESETS, ROOT, SEQUENCE, cli_binary

pytest.importorskip("mcap_ros2")
sys.path.insert(0, str(ROOT / "python" / "examples"))
import to_rosbag  # noqa: E402

import cairn  # noqa: E402


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([cli_binary(), "run", "--jobs", "1", *args], capture_output=True, text=True)


def records(path: Path) -> list[dict]:
    """The JSONL records, without what differs between a folder and a bag (timings, file names)."""
    out = []
    for line in path.read_text().splitlines():
        r = json.loads(line)
        r.pop("timings_ms", None)
        r.pop("image", None)
        out.append(r)
    return out


@pytest.fixture(scope="module")
def folder_runs(tmp_path_factory) -> dict[str, list[dict]]:
    d = tmp_path_factory.mktemp("folder")
    seq = run_cli("--input", str(SEQUENCE), "--match", "--preset", str(PRESETS / "faster_hazcam.ron"), "--out", str(d / "s.jsonl"))
    assert seq.returncode == 0, seq.stderr
    mast = run_cli("--input", str(MASTCAM), "--preset", str(PRESETS / "mars_mastcam.ron"), "--out", str(d / "m.jsonl"))
    assert mast.returncode == 0, mast.stderr
    return {"sequence": records(d / "s.jsonl"), "mastcam": records(d / "m.jsonl")}


@pytest.mark.parametrize("raw", [False, True], ids=["compressed", "raw"])
@pytest.mark.parametrize("source", ["sequence", "mastcam"])
def test_a_bag_gives_the_folder_hazards(folder_runs, tmp_path, source, raw):
    src, preset = (SEQUENCE, "faster_hazcam.ron") if source == "sequence" else (MASTCAM, "mars_mastcam.ron")
    bag = to_rosbag.write(src, tmp_path / "in.mcap", raw=raw)
    r = run_cli("--input", str(bag), "--preset", str(PRESETS / preset), "--out", str(tmp_path / "b.jsonl"))
    assert r.returncode == 0, r.stderr
    got = records(tmp_path / "b.jsonl")
    want = folder_runs[source]
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g == w
    if source == "sequence":
        # Poses from /tf placed the hazards in the world, as poses.csv does.
        assert any(h["position_world_m"] for rec in got for h in rec["hazards"])


def test_the_python_run_reads_bags_too(tmp_path, folder_runs):
    bag = to_rosbag.write(MASTCAM, tmp_path / "m.mcap")
    recs = cairn.run(bag, cairn.Preset.load(PRESETS / "mars_mastcam.ron"))
    got = [{k: v for k, v in r.items() if k not in ("timings_ms", "image", "maps")} for r in recs]
    assert got == folder_runs["mastcam"]
    assert recs[0]["image"] == "/mastcam/image/compressed@1700000000.000000000"


def test_the_python_run_reads_a_cut_bag_up_to_the_cut_and_warns(tmp_path):
    bag = to_rosbag.write(SEQUENCE, tmp_path / "s.mcap", frames=8)
    data = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    with pytest.raises(cairn.CairnError, match="cut.mcap: the bag is cut short"):
        cairn.run(cut)
    with pytest.warns(cairn.CairnWarning, match="cut.mcap: the bag is cut short"):
        recs = cairn.run(cut, cairn.Preset.load(PRESETS / "faster_hazcam.ron"), accept_damaged=True)
    assert 0 < len(recs) < 8


def test_list_shows_topics_and_the_choice(tmp_path):
    bag = to_rosbag.write(SEQUENCE, tmp_path / "s.mcap", frames=3)
    r = run_cli("--input", str(bag), "--list")
    assert r.returncode == 0, r.stderr
    assert re.search(r"/stereo/left/image_rect/compressed\s+sensor_msgs/msg/CompressedImage\s+cdr\s+3\n", r.stdout), r.stdout
    assert "cairn reads: left /stereo/left/image_rect/compressed, right /stereo/right/image_rect/compressed: 3 frames" in r.stdout
    assert "mounted, with poses" in r.stdout


def test_results_mcap_holds_every_frame(tmp_path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    bag = to_rosbag.write(SEQUENCE, tmp_path / "s.mcap", frames=6)
    out, jsonl = tmp_path / "results.mcap", tmp_path / "r.jsonl"
    r = run_cli("--input", str(bag), "--preset", str(PRESETS / "faster_hazcam.ron"), "--out", str(jsonl), "--mcap-out", str(out))
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in jsonl.read_text().splitlines()]
    by_topic: dict[str, list] = {}
    decode = DecoderFactory()
    with open(out, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                value = decode.decoder_for(channel.message_encoding, schema)(message.data)
            by_topic.setdefault(channel.topic, []).append((message.log_time, value))
    stamps = [1_700_000_000 * 10**9 + i * 100_000_000 for i in range(6)]
    for topic in ("/cairn/image", "/cairn/annotations", "/cairn/saliency", "/cairn/binary", "/cairn/disparity",
                  "/cairn/hazards", "/cairn/hazards_world", "/cairn/record"):
        assert [t for t, _ in by_topic[topic]] == stamps, topic
    assert [rec for _, rec in by_topic["/cairn/record"]] == lines
    for (t, scene), (_, world), rec in zip(by_topic["/cairn/hazards"], by_topic["/cairn/hazards_world"], lines):
        kept = [h for h in rec["hazards"] if h["status"] == "kept" and h["position_cam_m"]]
        (entity,) = scene.entities
        assert entity.frame_id == "left_optical"
        assert len(entity.spheres) == len(kept)
        for s, h in zip(entity.spheres, kept):
            p = s.pose.position
            assert [p.x, p.y, p.z] == pytest.approx(h["position_cam_m"], abs=1e-9)
            assert s.size.x == pytest.approx(h["diameter_m"])
        (wentity,) = world.entities
        assert wentity.frame_id == "odom"
        for s, h in zip(wentity.spheres, kept):
            assert [s.pose.position.x, s.pose.position.y, s.pose.position.z] == pytest.approx(h["position_world_m"], abs=1e-9)
    for (_, ann), rec in zip(by_topic["/cairn/annotations"], lines):
        boxes = [p for p in ann.points if len(p.points) == 4]
        assert len(boxes) >= len(rec["hazards"])
        first = rec["hazards"][0]["bbox"]
        assert [(q.x, q.y) for q in boxes[0].points][0] == (first[0], first[1])
    tfs = [(tf.parent_frame_id, tf.child_frame_id) for _, tf in by_topic["/cairn/tf"]]
    assert tfs.count(("odom", "base_link")) == 6 and tfs.count(("base_link", "left_optical")) == 6


def test_bad_bags_are_one_line_errors(tmp_path):
    from mcap_ros2.writer import Writer

    def one_line_error(*args: str) -> str:
        r = run_cli(*args)
        assert r.returncode != 0
        assert "panicked" not in r.stderr
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        return lines[-1]

    # A topic of another type.
    bag = to_rosbag.write(SEQUENCE, tmp_path / "s.mcap", frames=2)
    e = one_line_error("--input", str(bag), "--left-topic", "/tf")
    assert "s.mcap: --left-topic /tf carries tf2_msgs/msg/TFMessage, not sensor_msgs/msg/Image" in e
    # Cut short.
    data = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert "cut.mcap: the bag is cut short" in one_line_error("--input", str(cut))
    # A Bayer image: said so, the frame skipped.
    bayer = tmp_path / "bayer.mcap"
    with open(bayer, "wb") as f:
        w = Writer(f)
        s = w.register_msgdef("sensor_msgs/msg/Image", to_rosbag.DEFS["sensor_msgs/msg/Image"])
        msg = {"header": to_rosbag.header(to_rosbag.T0, "cam"), "height": 2, "width": 2, "encoding": "bayer_rggb8",
               "is_bigendian": 0, "step": 2, "data": bytes(4)}
        w.write_message("/cam/image_raw", s, msg, log_time=to_rosbag.T0)
        w.finish()
    r = run_cli("--input", str(bayer), "--out", str(tmp_path / "x.jsonl"))
    assert r.returncode != 0
    assert "image encoding 'bayer_rggb8' is not supported" in r.stderr and "bayer.mcap" in r.stderr
    # A stereo bag without CameraInfo.
    no_info = tmp_path / "noinfo.mcap"
    with open(no_info, "wb") as f:
        w = Writer(f)
        s = w.register_msgdef("sensor_msgs/msg/CompressedImage", to_rosbag.DEFS["sensor_msgs/msg/CompressedImage"])
        for side in ("left", "right"):
            jpg = (SEQUENCE / side / "0000.jpg").read_bytes()
            w.write_message(f"/stereo/{side}/image", s, {"header": to_rosbag.header(to_rosbag.T0, side), "format": "jpeg", "data": jpg},
                            log_time=to_rosbag.T0)
        w.finish()
    e = one_line_error("--input", str(no_info))
    assert "noinfo.mcap: no sensor_msgs/msg/CameraInfo for /stereo/left/image" in e
    # Left and right of different sizes: the frame is reported and skipped.
    sizes = tmp_path / "sizes.mcap"
    with open(sizes, "wb") as f:
        w = Writer(f)
        si = w.register_msgdef("sensor_msgs/msg/Image", to_rosbag.DEFS["sensor_msgs/msg/Image"])
        sc = w.register_msgdef("sensor_msgs/msg/CameraInfo", to_rosbag.DEFS["sensor_msgs/msg/CameraInfo"])
        for side, width, tx in (("left", 64, 0.0), ("right", 48, -6.0)):
            h = to_rosbag.header(to_rosbag.T0, side)
            info = {"header": h, "height": 48, "width": 64, "distortion_model": "", "d": [], "k": [50.0, 0, 32, 0, 50.0, 24, 0, 0, 1],
                    "r": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "p": [50.0, 0, 32, tx, 0, 50.0, 24, 0, 0, 0, 1, 0], "binning_x": 0,
                    "binning_y": 0, "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
            w.write_message(f"/stereo/{side}/camera_info", sc, info, log_time=to_rosbag.T0)
            img = {"header": h, "height": 48, "width": width, "encoding": "mono8", "is_bigendian": 0, "step": width,
                   "data": bytes(48 * width)}
            w.write_message(f"/stereo/{side}/image", si, img, log_time=to_rosbag.T0)
        w.finish()
    r = run_cli("--input", str(sizes), "--out", str(tmp_path / "y.jsonl"))
    assert r.returncode != 0 and "sizes.mcap" in r.stderr and "panicked" not in r.stderr
    assert "skipped frame 0" in r.stderr, r.stderr
