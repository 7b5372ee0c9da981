"""What-if probes of pathlet space's representation on the held-out footage.

A NumPy re-implementation of the representation rows of `jphmm chain`
(arc-length resampling along the natural cubic spline, the points
x = [c, a·t], the pathlet PCA over all offsets, PCHIP back to the frame rate)
in which the choices the Rust code fixes can be varied: the behaviour metric
(frame-PCA scaling with exponent gamma), the pathlet length, the time share,
and the way the residual is added back. The jump ratio is the one of
`jphmm realism` (fraction of steps above the footage's 99th-percentile speed
in the perceptual space of the held-out footage, divided by 0.01). With the
defaults it gives the `resample` and `pca` rows of `jphmm chain`.

Usage: python representation_probe.py TRACK [--holdout 0.1] [--cap 60]
"""

import argparse
import json
import struct

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.interpolate import CubicSpline, PchipInterpolator

ARC_SUBSTEPS = 4
MIN_STEP_FRAMES = 1e-3


def read_track(path):
    """A jphmm .track file: magic, u32 version, u32 header length, JSON, f64 rows."""
    with open(path, "rb") as f:
        if f.read(8) != b"JPHMMTRK":
            raise SystemExit(f"{path}: not a jphmm track file")
        _version, hlen = struct.unpack("<II", f.read(8))
        hdr = json.loads(f.read(hlen))
        n, d = hdr["frames"], hdr["dims"]
        x = np.frombuffer(f.read(n * d * 8), dtype="<f8")
    if x.size != n * d:
        raise SystemExit(f"{path}: truncated ({x.size} of {n * d} values)")
    return x.reshape(n, d)


def resample(y):
    """Arc-length resampling: M = N - 1 points and t = ln(dtau) (module docs of src/pathlet)."""
    m = len(y)
    cs = CubicSpline(np.arange(m), y, bc_type="natural")
    g = np.arange((m - 1) * ARC_SUBSTEPS + 1) / ARC_SUBSTEPS
    step = np.linalg.norm(np.diff(cs(g), axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    tau = np.interp(np.linspace(0.0, cum[-1], m), cum, g)
    return cs(tau[:-1]), np.log(np.maximum(np.diff(tau), MIN_STEP_FRAMES))


class Probe:
    def __init__(self, x, holdout):
        nh = int(round(len(x) * holdout))
        self.train, self.held = x[:-nh], x[-nh:]
        self.d = x.shape[1]
        h = self.held
        self.hmean = h.mean(0)
        w, v = np.linalg.eigh(np.cov((h - self.hmean).T))
        w, v = w[::-1], v[:, ::-1]
        k = min(6, int(np.searchsorted(np.cumsum(w) / w.sum(), 0.95)) + 1)
        self.perceptual = v[:, :k] / np.sqrt(w[:k])
        self.q99 = np.quantile(self.speeds(h), 0.99)
        tm = self.train.mean(0)
        wt, vt = np.linalg.eigh(np.cov((self.train - tm).T))
        self.frame_modes = (tm, wt[::-1], vt[:, ::-1])

    def speeds(self, z):
        return np.linalg.norm(np.diff((z - self.hmean) @ self.perceptual, axis=0), axis=1)

    def jump(self, z):
        return (self.speeds(z) > self.q99).mean() / 0.01

    def metric(self, gamma):
        tm, wt, vt = self.frame_modes
        w = np.maximum(wt, 1e-6 * wt[0])
        s = (w / w.mean()) ** (-gamma / 2)
        return (lambda z: ((z - tm) @ vt) * s), (lambda y: (y / s) @ vt.T + tm)

    def space(self, length, cap, share, gamma):
        fwd, inv = self.metric(gamma)
        c, t = resample(fwd(self.train))
        a = np.sqrt(share / (1 - share) * c.var(0).sum() / t.var())
        p = self.d + 1
        pts = np.hstack([c, a * t[:, None]])
        blocks = [pts[o: o + ((len(pts) - o) // length) * length].reshape(-1, length * p)
                  for o in range(length)]
        x = np.concatenate(blocks)
        mu = x.mean(0)
        e, v = np.linalg.eigh(np.cov((x - mu).T))
        e, v = e[::-1], v[:, ::-1]
        basis = v[:, :cap]
        resid = (x - mu) - ((x - mu) @ basis) @ basis.T
        ch, th = resample(fwd(self.held))
        ph = np.hstack([ch, a * th[:, None]])
        ph = ph[: (len(ph) // length) * length].reshape(-1, length * p)
        rec = ((ph - mu) @ basis) @ basis.T + mu
        kept = e[:cap].sum() / e.sum()
        return dict(a=a, t=t, p=p, inv=inv, ph=ph, rec=rec, resid=resid, kept=kept,
                    x=x - mu, modes=v, eig=e, held=ph - mu)

    def to_track(self, sp, rows):
        r = rows.reshape(-1, sp["p"])
        d, t = self.d, sp["t"]
        dt = np.exp(np.clip(r[:, d] / sp["a"], t.min(), t.max()))
        times = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
        return PchipInterpolator(times, sp["inv"](r[:, :d]))(np.arange(0.0, times[-1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("track")
    ap.add_argument("--holdout", type=float, default=0.1)
    ap.add_argument("--cap", type=int, default=60)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    pr = Probe(read_track(args.track), args.holdout)
    rng = np.random.default_rng(args.seed)
    cap = args.cap
    v = np.diff((pr.held - pr.hmean) @ pr.perceptual, axis=0)
    fast = v[np.linalg.norm(v, axis=1) > pr.q99]
    share = (fast**2).sum(0) / (fast**2).sum()
    print("held-out steps above the 99th percentile, share of their squared speed per perceptual component: "
          + ", ".join(f"{100 * x:.0f} %" for x in share) + "\n", flush=True)
    print("| probe | variance kept | jump ratio |\n|---|---|---|", flush=True)

    def row(name, kept, jr):
        print(f"| {name} | {kept:.3f} | {jr:.2f} |", flush=True)

    base = pr.space(10, cap, 0.2, 0.0)
    row("resample (l = 10, time share 0.2)", 1.0, pr.jump(pr.to_track(base, base["ph"])))
    row(f"cap {cap} (the `pca` row)", base["kept"], pr.jump(pr.to_track(base, base["rec"])))
    # gamma < 0 is the variance weighting w = -gamma (`--pathlet-variance-weight`)
    for gamma in (0.5, 1.0, -0.75, -1.0):
        sp = pr.space(10, cap, 0.2, gamma)
        row(f"behaviour metric, exponent {gamma}", sp["kept"], pr.jump(pr.to_track(sp, sp["rec"])))
    for length in (3, 5):
        sp = pr.space(length, cap, 0.2, 0.0)
        row(f"pathlet length {length}", sp["kept"], pr.jump(pr.to_track(sp, sp["rec"])))
    for share in (0.1, 0.35, 0.5, 0.65):
        sp = pr.space(10, cap, share, 0.0)
        row(f"time share {share}", sp["kept"], pr.jump(pr.to_track(sp, sp["rec"])))

    # the residual, on the default space: independent Gaussian noise with the
    # dropped modes' sd per pathlet coordinate, without and with the time column;
    # scaled per pathlet (by a draw from the training pathlets' residual norms,
    # or by the footage pathlet's own: an oracle); and the exact residual
    d, p = pr.d, base["p"]
    tcol = np.zeros(base["rec"].shape[1], bool)
    tcol[d::p] = True
    resid = base["resid"]
    sd_all = np.sqrt((resid**2).mean(0))
    sd = np.where(tcol, 0.0, sd_all)
    norm = np.sqrt((np.where(tcol, 0.0, resid) ** 2).sum(1))
    rms = np.sqrt((norm**2).mean())
    exact = base["ph"] - base["rec"]
    own = np.sqrt((np.where(tcol, 0.0, exact) ** 2).sum(1)) / rms

    def drawn(sdv, scale, draws=3):
        rec = base["rec"]
        return np.mean([pr.jump(pr.to_track(base, rec + rng.standard_normal(rec.shape) * sdv * scale[:, None]))
                        for _ in range(draws)])

    ones = np.ones(len(base["rec"]))
    row("+ independent residual", base["kept"], drawn(sd, ones))
    row("+ independent residual, time column too", base["kept"], drawn(sd_all, ones))
    row("+ residual scaled by a training pathlet's residual norm", base["kept"],
        drawn(sd, rng.choice(norm / rms, len(ones))))
    row("+ residual scaled by the footage pathlet's own residual norm (oracle)", base["kept"], drawn(sd, own))
    row("+ the exact behaviour residual (the footage's behaviour, the PCA's time)", base["kept"],
        pr.jump(pr.to_track(base, base["rec"] + np.where(tcol, 0.0, exact))))
    row("+ the exact time residual (the PCA's behaviour, the footage's time)", base["kept"],
        pr.jump(pr.to_track(base, base["rec"] + np.where(tcol, exact, 0.0))))

    # the dropped modes cap+1 … tail in their own basis: exactly (the `pca_cap{tail}`
    # row), drawn with their variances, and drawn per k-means cluster of the
    # leading cap coordinates (the cluster's mean and sd of each dropped mode)
    tail = 200
    v, e = base["modes"], base["eig"]
    vt = v[:, cap:tail]
    row(f"+ modes {cap + 1}–{tail} exactly (the cap-{tail} PCA)", e[:tail].sum() / e.sum(),
        pr.jump(pr.to_track(base, base["rec"] + base["held"] @ vt @ vt.T)))
    n = len(base["rec"])
    row(f"+ modes {cap + 1}–{tail} drawn with their variances", base["kept"],
        np.mean([pr.jump(pr.to_track(base, base["rec"] + (rng.standard_normal((n, tail - cap))
                                                        * np.sqrt(e[cap:tail])) @ vt.T))
                 for _ in range(3)]))
    head, tails = base["x"] @ v[:, :cap], base["x"] @ vt
    for clusters in (80, 400):
        cent, _ = kmeans2(head[::3], clusters, seed=args.seed, minit="++", iter=10)

        def assign(z):
            return np.concatenate([((z[i:i + 2000, None, :] - cent[None]) ** 2).sum(-1).argmin(1)
                                   for i in range(0, len(z), 2000)])

        lab = assign(head)
        mean = np.zeros((clusters, tail - cap))
        sdev = np.sqrt(e[cap:tail]) * np.ones((clusters, 1))
        for k in range(clusters):
            sel = tails[lab == k]
            if len(sel) > 2:
                mean[k], sdev[k] = sel.mean(0), sel.std(0)
        explained = 1 - ((tails - mean[lab]) ** 2).sum() / (tails**2).sum()
        lh = assign(base["held"] @ v[:, :cap])
        row(f"+ modes {cap + 1}–{tail} drawn per cluster of the leading {cap} ({clusters} clusters, "
            f"{100 * explained:.0f} % of their variance explained)", base["kept"],
            np.mean([pr.jump(pr.to_track(base, base["rec"] + (mean[lh] + rng.standard_normal((n, tail - cap))
                                                            * sdev[lh]) @ vt.T))
                     for _ in range(3)]))


if __name__ == "__main__":
    main()
