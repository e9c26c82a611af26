"""The engine runs with the GIL released."""

from __future__ import annotations

import threading
import time

import numpy as np

import cairn
from conftest import PRESETS, SEQUENCE


def big_image() -> np.ndarray:
    img = cairn.load_image(SEQUENCE / "left" / "0000.jpg")
    return np.ascontiguousarray(np.tile(img, (2, 2, 1)))


def test_python_threads_run_while_a_detector_works():
    det = cairn.Detector(cairn.Preset.load(PRESETS / "itti.ron"))
    img = big_image()
    t0 = time.perf_counter()
    det.detect(img)
    one = time.perf_counter() - t0
    done = threading.Event()
    worker = threading.Thread(target=lambda: (det.detect(img), done.set()))
    stamps = []
    worker.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    gaps = np.diff(stamps)
    # With the GIL held for the call, this loop would stop for the whole of it.
    assert len(stamps) > 10
    assert gaps.max() < 0.5 * one, (gaps.max(), one)


def test_two_detectors_on_two_threads_beat_one_after_the_other():
    dets = [cairn.Detector(cairn.Preset.load(PRESETS / "itti.ron")) for _ in range(2)]
    img = big_image()
    for d in dets:
        d.detect(img)

    def serial():
        t = time.perf_counter()
        for d in dets:
            d.detect(img)
        return time.perf_counter() - t

    def parallel():
        t = time.perf_counter()
        threads = [threading.Thread(target=d.detect, args=(img,)) for d in dets]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        return time.perf_counter() - t

    best_serial = min(serial() for _ in range(3))
    best_parallel = min(parallel() for _ in range(3))
    # Two cores: about half; the margin is for a shared, noisy machine.
    assert best_parallel < 0.85 * best_serial, (best_parallel, best_serial)
