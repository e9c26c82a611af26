"""Two Detectors on two Python threads against one after the other (the GIL released).

    python python/bench/threads.py [--runs 5]

Prints the best serial and parallel times and their ratio (about 0.5 on two free cores).
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

import numpy as np

import cairn

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    img = np.ascontiguousarray(np.tile(cairn.load_image(ROOT / "assets/demo/sequence/left/0000.jpg"), (2, 2, 1)))
    dets = [cairn.Detector(cairn.Preset.load(ROOT / "presets/itti.ron")) for _ in range(2)]
    for d in dets:
        d.detect(img)

    def serial() -> float:
        t = time.perf_counter()
        for d in dets:
            d.detect(img)
        return time.perf_counter() - t

    def parallel() -> float:
        t = time.perf_counter()
        threads = [threading.Thread(target=d.detect, args=(img,)) for d in dets]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        return time.perf_counter() - t

    s = min(serial() for _ in range(args.runs))
    p = min(parallel() for _ in range(args.runs))
    print(json.dumps({"serial_s": round(s, 4), "parallel_s": round(p, 4), "ratio": round(p / s, 3)}))


if __name__ == "__main__":
    main()
