"""dlib's 68-point face tracker on actor frames, and both trackers' point errors.

  dlib   --frames DIR --model shape_predictor_68_face_landmarks.dat --out dlib.csv
         runs dlib's HOG face detector and 68-point shape predictor on DIR/frame_NNNNNN.png
         (on a frame where the detector finds no face, the previous frame's box is used;
         before any detection, the whole image) and writes frame,x0,y0,...,x67,y67.
  errors --truth truth.csv --skip annotated.csv --tracker NAME=CSV ...
         prints each tracker's point error (mean point-to-point distance over the 68 points
         divided by the outer-eye-corner distance |p36 - p45| of the truth) over the frames
         not listed in --skip: median, p99, max, and frames above 10 %; and the same with
         each point's mean offset from the truth removed (a fixed difference in where the
         landmarks are defined, which a generic tracker's training mark-up brings).
"""
import argparse
import csv
import glob
import json
import os
import sys


def read_csv(path):
    rows = {}
    with open(path) as f:
        r = csv.reader(f)
        header = next(r)
        if header[0] != "frame":
            sys.exit(f"{path}: first column must be `frame`")
        for row in r:
            v = [float(x) for x in row[1:]]
            rows[int(row[0])] = [(v[2 * i], v[2 * i + 1]) for i in range(len(v) // 2)]
    return rows


def cmd_dlib(a):
    import dlib
    import numpy as np
    from PIL import Image

    det = dlib.get_frontal_face_detector()
    pred = dlib.shape_predictor(a.model)
    files = sorted(glob.glob(os.path.join(a.frames, "frame_*.png")))
    if not files:
        sys.exit(f"{a.frames}: no frame_NNNNNN.png files")
    box, missed = None, 0
    with open(a.out + ".tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame"] + [f"{c}{i}" for i in range(68) for c in "xy"])
        for p in files:
            k = int(os.path.basename(p)[6:12])
            img = np.asarray(Image.open(p).convert("RGB"))
            faces = det(img, 1)
            if faces:
                box = max(faces, key=lambda r: r.area())
            else:
                missed += 1
                if box is None:
                    box = dlib.rectangle(0, 0, img.shape[1] - 1, img.shape[0] - 1)
            s = pred(img, box)
            w.writerow([k] + [f"{v:.3f}" for i in range(68) for v in (s.part(i).x, s.part(i).y)])
    os.replace(a.out + ".tmp", a.out)
    json.dump({"frames": len(files), "no_face_detected": missed}, sys.stdout)
    print()


def point_error(fit, truth):
    iod = ((truth[36][0] - truth[45][0]) ** 2 + (truth[36][1] - truth[45][1]) ** 2) ** 0.5
    d = sum(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5 for a, b in zip(fit, truth))
    return d / len(fit) / iod


def quantile(v, q):
    s = sorted(v)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def debiased(fit, truth, frames):
    """`fit` with each point's mean offset from `truth` (over `frames`, in units of
    the eye-corner distance) removed: what a fixed re-definition of the landmarks
    (dlib's training mark-up places some points differently) would absorb."""
    n = len(truth[frames[0]])
    bias = [[0.0, 0.0] for _ in range(n)]
    for k in frames:
        t = truth[k]
        iod = ((t[36][0] - t[45][0]) ** 2 + (t[36][1] - t[45][1]) ** 2) ** 0.5
        for i in range(n):
            bias[i][0] += (fit[k][i][0] - t[i][0]) / iod / len(frames)
            bias[i][1] += (fit[k][i][1] - t[i][1]) / iod / len(frames)
    out = {}
    for k in frames:
        t = truth[k]
        iod = ((t[36][0] - t[45][0]) ** 2 + (t[36][1] - t[45][1]) ** 2) ** 0.5
        out[k] = [(p[0] - b[0] * iod, p[1] - b[1] * iod) for p, b in zip(fit[k], bias)]
    return out


def cmd_errors(a):
    truth = read_csv(a.truth)
    skip = set(read_csv(a.skip)) if a.skip else set()
    print(
        f"{'tracker':<8} {'frames':>6} {'median %':>9} {'p99 %':>7} {'max %':>7} {'>10 %':>6} | "
        f"mean offset per point removed: {'median %':>9} {'p99 %':>7} {'max %':>7}"
    )
    for spec in a.tracker:
        name, path = spec.split("=", 1)
        fit = read_csv(path)
        frames = [k for k in sorted(fit) if k not in skip and k in truth]
        e = [point_error(fit[k], truth[k]) for k in frames]
        fd = debiased(fit, truth, frames)
        d = [point_error(fd[k], truth[k]) for k in frames]
        print(
            f"{name:<8} {len(e):>6} {100 * quantile(e, 0.5):>9.2f} {100 * quantile(e, 0.99):>7.2f} "
            f"{100 * max(e):>7.2f} {sum(x > 0.10 for x in e):>6} | {'':>30} {100 * quantile(d, 0.5):>9.2f} "
            f"{100 * quantile(d, 0.99):>7.2f} {100 * max(d):>7.2f}"
        )


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dlib")
    d.add_argument("--frames", required=True)
    d.add_argument("--model", required=True)
    d.add_argument("--out", required=True)
    e = sub.add_parser("errors")
    e.add_argument("--truth", required=True)
    e.add_argument("--skip")
    e.add_argument("--tracker", action="append", required=True)
    a = ap.parse_args()
    {"dlib": cmd_dlib, "errors": cmd_errors}[a.cmd](a)


if __name__ == "__main__":
    main()
