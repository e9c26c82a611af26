"""Frames per second of cairn on one machine: the CLI (1 and N jobs), the binding, and Ray.

    python python/bench/throughput.py FOLDER [--preset P] [--copies K] [--cpus N] [--cli BIN]

FOLDER's images are copied K times into a temporary folder (distinct names), so the run is long
enough for a steady state. Prints one JSON line per way of running, and Ray's ratio to
`cairn run --jobs N` on the same images. Run it on a quiet machine; only ratios compare.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cairn


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--preset", type=Path, default=Path(__file__).resolve().parents[2] / "presets/mars_mastcam.ron")
    ap.add_argument("--copies", type=int, default=3)
    ap.add_argument("--cpus", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--cli", default=str(Path(__file__).resolve().parents[2] / "target/release/cairn"))
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="cairn-throughput-"))
    try:
        sources = sorted(p for p in args.folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png", ".tif"))
        for k in range(args.copies):
            for p in sources:
                shutil.copy(p, tmp / f"{k:02d}_{p.name}")
        n = args.copies * len(sources)
        preset = cairn.Preset.load(args.preset)
        results = {}

        def report(name: str, seconds: float, **extra) -> None:
            results[name] = n / seconds
            print(json.dumps({"way": name, "frames": n, "seconds": round(seconds, 3),
                              "frames_per_s": round(n / seconds, 2), **extra}), flush=True)

        for jobs in (1, args.cpus):
            out = tmp / f"cli{jobs}.jsonl"
            s = timed(lambda: subprocess.run(
                [args.cli, "run", "--input", str(tmp), "--preset", str(args.preset), "--out", str(out),
                 "--jobs", str(jobs)], check=True, capture_output=True))
            report(f"cli_jobs_{jobs}", s)
            out.unlink()
        det = cairn.Detector(preset)
        files = sorted(p for p in tmp.iterdir() if p.is_file())
        report("python_detect_file_1_thread", timed(lambda: [det.detect_file(p) for p in files]))
        report(f"python_run_jobs_{args.cpus}", timed(lambda: cairn.run(tmp, preset, jobs=args.cpus)))

        import ray

        import cairn.ray as cray

        start = timed(lambda: ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False))
        ray.data.DataContext.get_current().enable_progress_bars = False
        # As the CLI runs above: every record written (Parquet here, JSONL there).
        first = timed(lambda: cray.detect(tmp, preset, out=tmp / "ray0"))
        steady = timed(lambda: cray.detect(tmp, preset, out=tmp / "ray1"))
        report(f"ray_detect_{args.cpus}_cpus", steady, ray_init_s=round(start, 2), first_run_s=round(first, 2))
        ratio = results[f"ray_detect_{args.cpus}_cpus"] / results[f"cli_jobs_{args.cpus}"]
        print(json.dumps({"ray_over_cli_jobs": round(ratio, 3),
                          "cli_jobs_scaling": round(results[f"cli_jobs_{args.cpus}"] / results["cli_jobs_1"], 3)}))
        ray.shutdown()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
