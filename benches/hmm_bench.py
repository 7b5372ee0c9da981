#!/usr/bin/env python3
"""Helper of benches/hmm_vs_hmmlearn.sh.

  gen      --k K --d D --n N --seqs S --seed SEED --out DIR
           random sticky ground-truth HMM -> DIR/{truth.json,train.csv,lengths.txt,test.csv}
  hmmlearn --k K --train CSV --lengths TXT --test CSV --iters I [--rows R] --out JSON
           times hmmlearn 0.3.3 GaussianHMM(covariance_type="full") EM iterations
           (k-means init excluded, timed separately) on the first R rows (default all),
           and scores the held-out file
  fits     --k K --train CSV --lengths TXT --test CSV --iters I --seeds S --out JSON
           fits hmmlearn 0.3.3 GaussianHMM(covariance_type="full") (its own k-means
           initialisation, n_init=10) with random_state 0..S-1 and records each
           fit's held-out log-likelihood per observation
"""
import argparse
import json
import os
import time

import numpy as np


def gen(a):
    rng = np.random.default_rng(a.seed)
    k, d = a.k, a.d
    t = rng.uniform(size=(k, k)) + 1e-3
    np.fill_diagonal(t, 0.0)
    t = 0.1 * t / t.sum(axis=1, keepdims=True)
    np.fill_diagonal(t, 0.9)
    means = 2.0 * rng.normal(size=(k, d))
    chols = []
    covs = []
    for _ in range(k):
        w = rng.normal(size=(d, d))
        c = w @ w.T / d + 0.1 * np.eye(d)
        covs.append(c)
        chols.append(np.linalg.cholesky(c))
    start = np.full(k, 1.0 / k)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "truth.json"), "w") as f:
        json.dump({"startprob": start.tolist(), "transmat": t.tolist(), "means": means.tolist(),
                   "covars": [c.tolist() for c in covs]}, f)

    def sample(n, seqs, rng):
        lengths = [n // seqs + (1 if s < n % seqs else 0) for s in range(seqs)]
        states = np.empty(n, dtype=np.int64)
        cum = np.cumsum(t, axis=1)
        pos = 0
        for length in lengths:
            q = rng.integers(k)
            u = rng.uniform(size=length)
            for i in range(length):
                if i > 0:
                    q = min(int(np.searchsorted(cum[q], u[i] * cum[q, -1], side="right")), k - 1)
                states[pos + i] = q
            pos += length
        z = rng.normal(size=(n, d))
        x = np.empty((n, d))
        for s in range(k):
            idx = np.nonzero(states == s)[0]
            x[idx] = means[s] + z[idx] @ chols[s].T
        return x, lengths

    x, lengths = sample(a.n, a.seqs, rng)
    np.savetxt(os.path.join(a.out, "train.csv"), x, fmt="%.10g", delimiter=",")
    with open(os.path.join(a.out, "lengths.txt"), "w") as f:
        f.write("".join(f"{n}\n" for n in lengths))
    xt, _ = sample(max(a.n // 10, 1), 1, rng)
    np.savetxt(os.path.join(a.out, "test.csv"), xt, fmt="%.10g", delimiter=",")


def bench_hmmlearn(a):
    from hmmlearn.hmm import GaussianHMM
    x = np.loadtxt(a.train, delimiter=",", ndmin=2)
    lengths = [int(v) for v in open(a.lengths).read().split()]
    if a.rows and a.rows < len(x):
        # Keep whole sequences' prefixes: scale every sequence down proportionally.
        frac = a.rows / len(x)
        parts, new_len, pos = [], [], 0
        for n in lengths:
            m = max(1, int(round(n * frac)))
            parts.append(x[pos:pos + m])
            new_len.append(m)
            pos += n
        x = np.concatenate(parts)
        lengths = new_len
    xt = np.loadtxt(a.test, delimiter=",", ndmin=2)
    m = GaussianHMM(n_components=a.k, covariance_type="full", n_iter=a.iters, tol=0.0,
                    random_state=0, implementation="log")
    t0, c0 = time.perf_counter(), time.process_time()
    m._init(x, lengths)
    m._check()
    init_s = time.perf_counter() - t0
    m.init_params = ""
    t1, c1 = time.perf_counter(), time.process_time()
    m.fit(x, lengths)
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    iters = len(m.monitor_.history)
    held = m.score(xt) / len(xt)
    out = {"rows": len(x), "iterations": iters, "seconds_per_iteration": wall / iters,
           "cpu_seconds_per_iteration": cpu / iters, "init_seconds": init_s,
           "heldout_ll_per_obs": held, "log_likelihoods": list(m.monitor_.history)}
    with open(a.out, "w") as f:
        json.dump(out, f)
    print(json.dumps(out))


def fits(a):
    from hmmlearn.hmm import GaussianHMM
    x = np.loadtxt(a.train, delimiter=",", ndmin=2)
    lengths = [int(v) for v in open(a.lengths).read().split()]
    xt = np.loadtxt(a.test, delimiter=",", ndmin=2)
    rows = []
    for seed in range(a.seeds):
        m = GaussianHMM(n_components=a.k, covariance_type="full", n_iter=a.iters,
                        random_state=seed, implementation="log")
        m.fit(x, lengths)
        rows.append({"seed": seed, "heldout_ll_per_obs": m.score(xt) / len(xt),
                     "iterations": len(m.monitor_.history)})
    with open(a.out, "w") as f:
        json.dump({"fits": rows}, f)


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("gen")
    for k in ["k", "d", "n", "seqs", "seed"]:
        g.add_argument(f"--{k}", type=int, required=True)
    g.add_argument("--out", required=True)
    h = sub.add_parser("hmmlearn")
    h.add_argument("--k", type=int, required=True)
    h.add_argument("--iters", type=int, default=1)
    h.add_argument("--rows", type=int, default=0)
    for k in ["train", "lengths", "test", "out"]:
        h.add_argument(f"--{k}", required=True)
    f = sub.add_parser("fits")
    for k in ["k", "iters", "seeds"]:
        f.add_argument(f"--{k}", type=int, required=True)
    for k in ["train", "lengths", "test", "out"]:
        f.add_argument(f"--{k}", required=True)
    a = p.parse_args()
    {"gen": gen, "hmmlearn": bench_hmmlearn, "fits": fits}[a.cmd](a)


if __name__ == "__main__":
    main()
