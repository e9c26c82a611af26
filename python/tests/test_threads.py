"""The engine runs with the GIL released: a Python thread keeps running while a detector works.

(How much two detectors on two threads gain is a speed figure, not a test: `python/bench/threads.py`.)"""

from __future__ import annotations

import threading
import time

import numpy as np

import cairn
from conftest import PRESETS, SEQUENCE


def big_image() -> np.ndarray:
    """A 2560×1920 frame (the demo's, tiled): a detect call of a few hundred milliseconds."""
    img = cairn.load_image(SEQUENCE / "left" / "0000.jpg")
    return np.ascontiguousarray(np.tile(img, (4, 4, 1)))


def largest_gap_while_detecting(det: cairn.Detector, img: np.ndarray) -> tuple[float, float]:
    """The longest this thread went without running while another thread's detect call ran,
    and how long the call took."""
    done = threading.Event()
    span = []

    def work():
        t = time.perf_counter()
        det.detect(img)
        span.append(time.perf_counter() - t)
        done.set()

    worker = threading.Thread(target=work)
    stamps = [time.perf_counter()]
    worker.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    return float(np.diff(stamps).max()), span[0]


def test_python_threads_run_while_a_detector_works():
    det = cairn.Detector(cairn.Preset.load(PRESETS / "itti.ron"))
    img = big_image()
    det.detect(img)
    # With the GIL held for the call, this thread would stop for the whole of it (the gap would
    # be the call's length); released, it runs every millisecond or so. Best of three, so a busy
    # machine's scheduling hiccup does not decide it.
    gap, call = min(largest_gap_while_detecting(det, img) for _ in range(3))
    assert gap < 0.5 * call, (gap, call)
