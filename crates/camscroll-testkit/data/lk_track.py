#!/usr/bin/env python3
"""The job camscroll's flow worker does, written as a user would in OpenCV-Python.

Modelled on OpenCV's own samples/python/lk_track.py: tracks followed with pyramidal
Lucas-Kanade forward and backward on plain images (calcOpticalFlowPyrLK as the sample calls
it), kept when the forward-backward error is below 1 px, new corners from goodFeaturesToTrack
every 5 frames on a mask that excludes the current tracks. The device motion of a frame is
minus the per-axis median of the surviving tracks' vectors.

Two parameter sets:
  --params paper    (default) the paper's 40 features (quality 0.01, min distance 8) and
                    OpenCV's default LK parameters: window 21, 3 pyramid levels, 30 iterations,
                    eps 0.01. The same feature budget as camscroll.
  --params sample   lk_track.py's own: up to 500 corners (quality 0.3, min distance 7,
                    block 7), window 15, 2 levels, 10 iterations, eps 0.03.

With --fit similarity (the stress benchmark's second reference), the surviving tracks are fitted
with a similarity (cv2.estimateAffinePartial2D, RANSAC, 1 px) instead, and the device motion is
that of the frame centre ((W-1)/2, (H-1)/2); the output then also has per-frame `rotation`
(radians, the content turning counter-clockwise on screen positive) and `zoom` (the scale
change: 0.01 = the content grew 1 %).

Usage: lk_track.py CLIP.y4m [--params paper|sample] [--fit median|similarity] [--threads N]
Prints one JSON object: per-frame compute time (ms, file reading excluded), the device motion
of every frame, and the median number of tracks.
"""
import argparse
import json
import sys
import time

import cv2
import numpy as np

PARAMS = {
    "paper": (
        dict(winSize=(21, 21), maxLevel=3,
             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)),
        dict(maxCorners=40, qualityLevel=0.01, minDistance=8, blockSize=3),
    ),
    "sample": (
        dict(winSize=(15, 15), maxLevel=2,
             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.03)),
        dict(maxCorners=500, qualityLevel=0.3, minDistance=7, blockSize=7),
    ),
}
DETECT_INTERVAL = 5


def frames(path):
    with open(path, "rb") as f:
        header = f.readline().split()
        if not header or header[0] != b"YUV4MPEG2":
            sys.exit(f"{path}: not a YUV4MPEG2 file")
        tags = {t[:1]: t[1:].decode() for t in header[1:]}
        w, h = int(tags[b"W"]), int(tags[b"H"])
        cs = tags.get(b"C", "420jpeg")
        size = w * h if cs == "mono" else w * h + 2 * ((w + 1) // 2) * ((h + 1) // 2)
        while f.readline():
            data = f.read(size)
            if len(data) < size:
                sys.exit(f"{path}: truncated frame")
            yield np.frombuffer(data, np.uint8, w * h).reshape(h, w)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("clip")
    ap.add_argument("--params", choices=sorted(PARAMS), default="paper")
    ap.add_argument("--fit", choices=["median", "similarity"], default="median")
    ap.add_argument("--threads", type=int, default=-1, help="cv2.setNumThreads (default: OpenCV's)")
    a = ap.parse_args()
    lk_params, feature_params = PARAMS[a.params]
    max_tracks = feature_params["maxCorners"]
    if a.threads >= 0:
        cv2.setNumThreads(a.threads)
    prev = None
    tracks = np.empty((0, 1, 2), np.float32)
    times, motion, counts, rotation, zoom = [], [], [], [], []
    for idx, img in enumerate(frames(a.clip)):
        t0 = time.perf_counter()
        v, rot, zm = (0.0, 0.0), 0.0, 0.0
        if prev is not None and len(tracks) > 0:
            p1, _st, _err = cv2.calcOpticalFlowPyrLK(prev, img, tracks, None, **lk_params)
            p0r, _st, _err = cv2.calcOpticalFlowPyrLK(img, prev, p1, None, **lk_params)
            good = np.abs(tracks - p0r).reshape(-1, 2).max(-1) < 1
            fit = None
            if a.fit == "similarity" and good.sum() >= 3:
                fit, _inliers = cv2.estimateAffinePartial2D(
                    tracks[good], p1[good], method=cv2.RANSAC, ransacReprojThreshold=1.0)
            if fit is not None:
                h, w = img.shape
                c = np.array([(w - 1) / 2, (h - 1) / 2])
                moved = fit[:, :2] @ c + fit[:, 2] - c
                v = (-float(moved[0]), -float(moved[1]))
                rot = -float(np.arctan2(fit[1, 0], fit[0, 0]))
                zm = float(np.hypot(fit[0, 0], fit[1, 0])) - 1.0
            elif good.any():
                m = np.median((p1 - tracks).reshape(-1, 2)[good], axis=0)
                v = (-float(m[0]), -float(m[1]))
            tracks = p1[good].reshape(-1, 1, 2)
        if idx % DETECT_INTERVAL == 0 and len(tracks) < max_tracks:
            mask = np.full_like(img, 255)
            for x, y in np.int32(tracks).reshape(-1, 2):
                cv2.circle(mask, (int(x), int(y)), 5, 0, -1)
            params = dict(feature_params, maxCorners=max_tracks - len(tracks))
            p = cv2.goodFeaturesToTrack(img, mask=mask, **params)
            if p is not None:
                tracks = np.concatenate([tracks, np.float32(p).reshape(-1, 1, 2)])
        counts.append(len(tracks))
        prev = img
        times.append((time.perf_counter() - t0) * 1e3)
        motion.append(v)
        rotation.append(rot)
        zoom.append(zm)
    counts.sort()
    out = {"opencv": cv2.__version__, "params": a.params, "frame_ms": times, "motion": motion,
           "tracks": counts[len(counts) // 2]}
    if a.fit == "similarity":
        out.update(fit="similarity", rotation=rotation, zoom=zoom)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
