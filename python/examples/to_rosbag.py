"""Turns cairn's bundled data into ROS 2 bags (MCAP), written with the `mcap` and
`mcap-ros2-support` packages: an independent writer for cairn's bag reader.

    python python/examples/to_rosbag.py SEQUENCE_OR_IMAGES OUT.mcap [--raw] [--frames N]

A stereo sequence folder (`rig.ron`, `left/`, `right/`, `poses.csv`) becomes
`/stereo/{left,right}/image_rect[/compressed]` (`sensor_msgs/msg/CompressedImage` with the files'
own JPEG/PNG bytes, or `sensor_msgs/msg/Image` rgb8 with `--raw`), their
`/stereo/{left,right}/camera_info` (the rig's K and P, the right P carrying -fx * baseline),
`/tf_static` (base_link -> left_optical, the rig's mount) and `/tf` (odom -> base_link, the
poses). A folder of images becomes `/mastcam/image[/compressed]`, one camera. Frames are 0.1 s
apart from 1 700 000 000 s; the right image is logged 1 ms after the left, with the same stamp.

`assets/demo/drive.mcap` was made with
`python python/examples/to_rosbag.py assets/demo/sequence assets/demo/drive.mcap --frames 4`.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from pathlib import Path

from mcap_ros2.writer import Writer

T0 = 1_700_000_000 * 10**9
PERIOD = 100_000_000
SEP = "=" * 80 + "\n"

TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
DEFS = {
    "sensor_msgs/msg/Image": "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + SEP + HEADER + SEP + TIME,
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n" + SEP + HEADER + SEP + TIME,
    "sensor_msgs/msg/CameraInfo": "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n"
    "sensor_msgs/RegionOfInterest roi\n" + SEP + HEADER + SEP + TIME + SEP
    + "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n" + SEP
    + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n" + SEP
    + HEADER + SEP + TIME + SEP
    + "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n" + SEP
    + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n" + SEP
    + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
}


def header(t: int, frame: str) -> dict:
    return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": frame}


def read_rig(path: Path) -> dict:
    """The numbers of a rig.ron (the short form with a mount)."""
    text = path.read_text()
    num = lambda k: float(re.search(rf"\b{k}\s*:\s*([-0-9.eE+]+)", text).group(1))  # noqa: E731
    return {k: num(k) for k in ("width", "height", "fx", "fy", "cx", "cy", "baseline_m", "height_m", "tilt_deg")}


def mount_quaternion(tilt_deg: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the camera-optical frame in the rover frame (x fwd, y left, z up) for a
    camera looking forward, tilted down by `tilt_deg`: columns x_cam, y_cam, z_cam of cairn's
    Mount::rover_from_camera."""
    s, c = math.sin(math.radians(tilt_deg)), math.cos(math.radians(tilt_deg))
    m = [[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        q = math.sqrt(tr + 1.0) * 2
        return ((m[2][1] - m[1][2]) / q, (m[0][2] - m[2][0]) / q, (m[1][0] - m[0][1]) / q, 0.25 * q)
    if m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        q = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2
        return (0.25 * q, (m[0][1] + m[1][0]) / q, (m[0][2] + m[2][0]) / q, (m[2][1] - m[1][2]) / q)
    if m[1][1] > m[2][2]:
        q = math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2
        return ((m[0][1] + m[1][0]) / q, 0.25 * q, (m[1][2] + m[2][1]) / q, (m[0][2] - m[2][0]) / q)
    q = math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2
    return ((m[0][2] + m[2][0]) / q, (m[1][2] + m[2][1]) / q, 0.25 * q, (m[1][0] - m[0][1]) / q)


def image_message(path: Path, t: int, frame: str, raw: bool) -> dict:
    if not raw:
        fmt = "png" if path.suffix.lower() == ".png" else "jpeg"
        return {"header": header(t, frame), "format": fmt, "data": path.read_bytes()}
    import cairn  # the engine's decoder, so the pixels are exactly what cairn reads from the file
    import numpy as np

    rgb = cairn.load_image(path)
    if rgb.ndim == 2:
        rgb = np.stack([rgb] * 3, axis=-1)
    rgb = np.ascontiguousarray(rgb[..., :3])
    if rgb.dtype != np.uint8:
        raise SystemExit(f"{path}: --raw writes 8-bit images only")
    h, w, _ = rgb.shape
    return {"header": header(t, frame), "height": h, "width": w, "encoding": "rgb8", "is_bigendian": 0,
            "step": 3 * w, "data": rgb.tobytes()}


def write(source: Path, out: Path, raw: bool = False, frames: int | None = None) -> Path:
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=512 * 1024)
        schemas = {name: w.register_msgdef(name, text) for name, text in DEFS.items()}
        kind = "sensor_msgs/msg/Image" if raw else "sensor_msgs/msg/CompressedImage"
        suffix = "image_rect" if raw else "image_rect/compressed"
        if (source / "rig.ron").is_file():
            rig = read_rig(source / "rig.ron")
            qx, qy, qz, qw = mount_quaternion(rig["tilt_deg"])
            mount = {"header": header(T0, "base_link"), "child_frame_id": "left_optical",
                     "transform": {"translation": {"x": 0.0, "y": 0.0, "z": rig["height_m"]},
                                   "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
            w.write_message("/tf_static", schemas["tf2_msgs/msg/TFMessage"], {"transforms": [mount]}, log_time=T0, publish_time=T0)
            poses = {}
            if (source / "poses.csv").is_file():
                for row in csv.DictReader(open(source / "poses.csv")):
                    poses[int(row["frame"])] = row
            lefts = sorted(p for p in (source / "left").iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            for i, left in enumerate(lefts[:frames]):
                t = T0 + i * PERIOD
                k = [rig["fx"], 0.0, rig["cx"], 0.0, rig["fy"], rig["cy"], 0.0, 0.0, 1.0]
                for side, tx in (("left", 0.0), ("right", -rig["fx"] * rig["baseline_m"])):
                    info = {"header": header(t, f"{side}_optical"), "height": int(rig["height"]), "width": int(rig["width"]),
                            "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": k,
                            "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                            "p": [rig["fx"], 0.0, rig["cx"], tx, 0.0, rig["fy"], rig["cy"], 0.0, 0.0, 0.0, 1.0, 0.0],
                            "binning_x": 0, "binning_y": 0,
                            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
                    w.write_message(f"/stereo/{side}/camera_info", schemas["sensor_msgs/msg/CameraInfo"], info, log_time=t, publish_time=t)
                if i in poses:
                    p = poses[i]
                    tf = {"header": header(t, "odom"), "child_frame_id": "base_link",
                          "transform": {"translation": {k: float(p[k]) for k in "xyz"},
                                        "rotation": {k: float(p["q" + k]) for k in "xyzw"}}}
                    w.write_message("/tf", schemas["tf2_msgs/msg/TFMessage"], {"transforms": [tf]}, log_time=t, publish_time=t)
                for side in ("left", "right"):
                    img = image_message(source / side / left.name, t, f"{side}_optical", raw)
                    w.write_message(f"/stereo/{side}/{suffix}", schemas[kind], img, log_time=t + 1_000_000, publish_time=t)
        else:
            images = sorted(p for p in source.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            topic = "/mastcam/image" if raw else "/mastcam/image/compressed"
            for i, p in enumerate(images[:frames]):
                t = T0 + i * PERIOD
                w.write_message(topic, schemas[kind], image_message(p, t, "mastcam", raw), log_time=t, publish_time=t)
        w.finish()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--raw", action="store_true", help="sensor_msgs/msg/Image rgb8 instead of CompressedImage")
    ap.add_argument("--frames", type=int, default=None)
    a = ap.parse_args()
    write(a.source, a.out, a.raw, a.frames)
    print(f"{a.out}: written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
