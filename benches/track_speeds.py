"""Frame-speed statistics of a track's held-out footage and of generated clips.

  python3 benches/track_speeds.py TRACK.csv HOLDOUT NAME=CLIP.csv[,CLIP.csv...] ...

TRACK.csv and the clips are `jphmm track export` CSVs (frame, then one column per
behaviour coordinate). Every coordinate is divided by its standard deviation over the
training part (the first 1 − HOLDOUT of the track); a frame's speed is the length of
its step in those units. Printed per row: the median and 99th percentile of the
speed, its kurtosis, the median acceleration (second difference), and the lag-1
correlation of the velocity. Needs numpy.
"""
import sys

import numpy as np


def load(path):
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, 1:]


def stats(clips, sd):
    v = [np.diff(c / sd, axis=0) for c in clips]
    s = np.sqrt((np.concatenate(v) ** 2).sum(1))
    a = np.sqrt((np.concatenate([np.diff(c / sd, 2, axis=0) for c in clips]) ** 2).sum(1))
    lag = np.mean([np.corrcoef(x[:-1].ravel(), x[1:].ravel())[0, 1] for x in v])
    kurt = ((s - s.mean()) ** 4).mean() / s.var() ** 2
    return [np.median(s), np.percentile(s, 99), kurt, np.median(a), lag]


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    track, holdout = load(sys.argv[1]), float(sys.argv[2])
    n = int(round(len(track) * (1 - holdout)))
    sd = track[:n].std(0) + 1e-12
    rows = [("held-out footage", [track[n:]])]
    for arg in sys.argv[3:]:
        name, files = arg.split("=", 1)
        rows.append((name, [load(f) for f in files.split(",")]))
    print("| clips | speed median | speed p99 | speed kurtosis | acceleration median | velocity lag-1 correlation |")
    print("|---|---|---|---|---|---|")
    for name, clips in rows:
        print(f"| {name} | " + " | ".join(f"{x:.2f}" for x in stats(clips, sd)) + " |")


if __name__ == "__main__":
    main()
