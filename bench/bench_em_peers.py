#!/usr/bin/python3
"""scikit-learn side of bench_em: the same data and initial parameters, one core.

Usage: bench_em_peers.py DIR ITERATIONS
DIR holds data.bin (t x M float64, row-major) and init.txt (N M, then N lines of
weight, mean[M], covariance[M*M] row-major) written by bench_em. Prints key=value lines.
"""
import os
import sys
import time
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_info, threadpool_limits  # noqa: E402
from sklearn.exceptions import ConvergenceWarning  # noqa: E402
from sklearn.mixture import GaussianMixture  # noqa: E402
import sklearn  # noqa: E402


def main():
    d, iterations = sys.argv[1], int(sys.argv[2])
    with open(os.path.join(d, "init.txt")) as f:
        n, m = (int(v) for v in f.readline().split())
        rows = [np.array(f.readline().split(), dtype=float) for _ in range(n)]
    x = np.fromfile(os.path.join(d, "data.bin"), dtype=np.float64).reshape(-1, m)
    weights = np.array([r[0] for r in rows])
    means = np.array([r[1:1 + m] for r in rows])
    covs = np.array([r[1 + m:].reshape(m, m) for r in rows])
    precisions = np.array([np.linalg.inv(c) for c in covs])
    warnings.simplefilter("ignore", ConvergenceWarning)
    with threadpool_limits(limits=1):
        threads = sorted({p.get("num_threads") for p in threadpool_info()})
        print("sklearn_version=%s" % sklearn.__version__)
        print("sklearn_threads=%s" % ",".join(str(t) for t in threads))
        # Fixed iteration count from the given parameters: tol=0 never stops early;
        # init_params='random_from_data' only seeds resp, which the *_init arguments override.
        gm = GaussianMixture(n_components=n, covariance_type="full", max_iter=iterations, tol=0.0,
                             reg_covar=1e-6, weights_init=weights, means_init=means,
                             precisions_init=precisions, init_params="random_from_data",
                             random_state=0)
        cpu = wall = float("inf")
        for _ in range(3):
            c0, w0 = time.process_time(), time.perf_counter()
            gm.fit(x)
            cpu = min(cpu, time.process_time() - c0)
            wall = min(wall, time.perf_counter() - w0)
        print("sklearn_iterations=%d" % gm.n_iter_)
        print("sklearn_cpu_ms_per_iteration=%.3f" % (1e3 * cpu / iterations))
        print("sklearn_wall_ms_per_iteration=%.3f" % (1e3 * wall / iterations))
        # lower_bound_ is the mean log-likelihood of the last E-step [nats per observation].
        print("sklearn_mean_loglik=%.9f" % gm.lower_bound_)
        # The usual way to choose N with scikit-learn: a BIC sweep, default settings.
        c0, w0 = time.process_time(), time.perf_counter()
        bics = []
        for k in range(1, 13):
            bics.append(GaussianMixture(n_components=k, covariance_type="full", random_state=0).fit(x).bic(x))
        print("sklearn_bic_sweep_cpu_s=%.3f" % (time.process_time() - c0))
        print("sklearn_bic_sweep_wall_s=%.3f" % (time.perf_counter() - w0))
        print("sklearn_bic_best_n=%d" % (1 + int(np.argmin(bics))))


if __name__ == "__main__":
    main()
