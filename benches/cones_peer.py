#!/usr/bin/env python3
"""OpenCV SGBM on a rectified pair with the peer harness's matcher settings, scored like
`cairn disparity --truth`: bad-1 / bad-2 (invalid counts as bad) and mean absolute error over the
pixels where the truth is known and the mask (if given) is white.

    python benches/cones_peer.py LEFT RIGHT TRUTH [MASK]
"""
import json
import sys
import time

import cv2
import numpy as np

NUM_DISP = 64  # as ../shared/peers/opencv_pipeline.py


def sgbm(bs, mode):
    return cv2.StereoSGBM_create(minDisparity=0, numDisparities=NUM_DISP, blockSize=bs, P1=8 * bs * bs,
                                 P2=32 * bs * bs, disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
                                 speckleRange=2, mode=mode)


def score(pred, truth, mask):
    sel = (truth > 0) & np.isfinite(truth)
    if mask is not None:
        sel &= mask
    valid = (pred > 0) & np.isfinite(pred)
    err = np.abs(pred - truth)
    n = int(sel.sum())
    bad = lambda t: float(100.0 * ((~valid | (err > t)) & sel).sum() / n)  # noqa: E731
    given = valid & sel
    return {"scored_px": n, "bad1_pct": bad(1.0), "bad2_pct": bad(2.0),
            "mae_px": float(err[given].mean()), "density_pct": float(100.0 * given.sum() / n)}


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    gl = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)
    gr = cv2.imread(sys.argv[2], cv2.IMREAD_GRAYSCALE)
    truth = cv2.imread(sys.argv[3], cv2.IMREAD_UNCHANGED).astype(np.float32)
    mask = None
    if len(sys.argv) == 5:
        m = cv2.imread(sys.argv[4], cv2.IMREAD_GRAYSCALE)
        mask = m >= 127
    cv2.setNumThreads(1)
    for name, bs, mode in (("disparity_sgbm_b5", 5, cv2.StereoSGBM_MODE_SGBM),
                           ("disparity_sgbm3way_b5", 5, cv2.StereoSGBM_MODE_SGBM_3WAY)):
        m = sgbm(bs, mode)
        d16 = m.compute(gl, gr)
        ts = []
        for _ in range(10):
            t0 = time.perf_counter()
            m.compute(gl, gr)
            ts.append((time.perf_counter() - t0) * 1e3)
        pred = d16.astype(np.float32) / 16.0
        pred[d16 < 0] = 0
        print(json.dumps({"matcher": name, "median_ms": round(sorted(ts)[len(ts) // 2], 3), **score(pred, truth, mask)}))


if __name__ == "__main__":
    main()
