#!/usr/bin/python3
"""Compares two outputs of em_sweep (bench/em_sweep.cpp): same cases, same iteration counts and
convergence flags, and the parameters equal to TOL relative (default 1e-12).

Relative is normwise, per parameter, in the units EM computes in (the --measure default,
"em"): EmData standardises each feature, x_std = (x - centre) / scale (em_sweep prints both),
and the M-step forms a covariance as R = S2 / n - mu mu^T (eq. 9) from the raw second moment
S2 / n. So a covariance is compared relative to that moment, ||R_a - R_b||_max / ||R_a + mu_a
mu_a^T||_max in standardised units; a mean relative to max(||mu_std||_max, 1) (the data's own
spread is 1 there); the weight vector relative to its largest weight; the log-likelihood to
itself. A rounding error of the additions in S2 is relative to S2, not to R: a state whose
variance is 1/3400 of its S2 / n (case 15: a place 1.42 data standard deviations off-centre,
1/12.65 of the data variance wide) has R determined only to ~7.5e-13 per ulp of S2 / n, and the
previous code itself moves it by one such ulp when the same rows come in another order
(em_sweep --row-order).

--measure plain: ||a - b||_max / ||a||_max per parameter in feature units (the check before,
strict where R is far smaller than S2 / n; for comparison).
delta is summed in float (em.h): it is compared to 1e-5 relative.

--noise R1.txt [R2.txt ...]: runs of A's build on the same rows in other orders (em_sweep
--row-order K): per case, A's own rounding spread, the largest difference between A and those
runs. A case also agrees when B is within twice that spread of A (B is then as close to A as A
is to itself: the case is ill-conditioned, e.g. a state at the covariance floor 1e5 times
narrower along one direction than along another, where rounding anywhere moves the fit by
~1e5 eps). Reported separately: how many cases needed it.

Usage: compare_em_sweep.py A.txt B.txt [--tol 1e-12] [--measure em|plain] [--noise R.txt ...]
exit 0 when all agree, 1 otherwise.
"""
import sys


def parse(path):
    cases = {}
    with open(path) as f:
        for line in f:
            tok = line.split()
            if not tok or tok[0] != "case":
                continue
            head = dict(zip(tok[0:16:2], tok[1:16:2]))
            rest = tok[16:]
            i = rest.index("w")
            ll = float(rest[i - 1])
            delta = float(head["delta"])  # tok[14:16] (rest[i - 3] was the line's last number)
            j, k = rest.index("mu"), rest.index("R")
            m, n = int(head["m"]), int(head["n"])
            end = rest.index("centre") if "centre" in rest else len(rest)
            mu = [float(v) for v in rest[j + 1:k]]
            cov = [float(v) for v in rest[k + 1:end]]
            tri = m * (m + 1) // 2
            centre, scale = [0.0] * m, [1.0] * m
            if end < len(rest):
                c = rest.index("scale")
                centre = [float(v) for v in rest[end + 1:c]]
                scale = [float(v) for v in rest[c + 1:]]
            cases[int(head["case"])] = {
                "it": int(head["it"]), "conv": int(head["conv"]), "delta": delta, "ll": ll, "m": m, "n": n,
                "w": [float(v) for v in rest[i + 1:j]], "mu": [mu[s * m:(s + 1) * m] for s in range(n)],
                "cov": [cov[s * tri:(s + 1) * tri] for s in range(n)], "centre": centre, "scale": scale,
                "label": " ".join(tok[0:10]),
            }
    return cases


def rel(a, b, floor):
    return abs(a - b) / max(abs(a), abs(b), floor, 1e-300)


def normwise(a, b, scale=None):
    if scale is None:
        scale = max([abs(v) for v in a] + [abs(v) for v in b])
    return max(abs(p - q) for p, q in zip(a, b)) / max(scale, 1e-300)


def differences(x, y, measure):
    """The largest relative difference of x's and y's parameters (see the module's doc)."""
    d = [normwise(x["w"], y["w"])]
    m, sc, ce = x["m"], x["scale"], x["centre"]
    pairs = [(a, b) for a in range(m) for b in range(a + 1)]  # the lower triangle, row by row
    for mu_a, mu_b, r_a, r_b in zip(x["mu"], y["mu"], x["cov"], y["cov"]):
        if measure == "plain":
            d += [normwise(mu_a, mu_b), normwise(r_a, r_b)]
            continue
        za = [(v - c) / s for v, c, s in zip(mu_a, ce, sc)]
        zb = [(v - c) / s for v, c, s in zip(mu_b, ce, sc)]
        d.append(normwise(za, zb, max([abs(v) for v in za] + [1.0])))
        ra = [r / (sc[a] * sc[b]) for r, (a, b) in zip(r_a, pairs)]
        rb = [r / (sc[a] * sc[b]) for r, (a, b) in zip(r_b, pairs)]
        s2 = [r + za[a] * za[b] for r, (a, b) in zip(ra, pairs)]  # S2 / n, standardised
        d.append(normwise(ra, rb, max(abs(v) for v in s2)))
    return max(d + [rel(x["ll"], y["ll"], 0.0)])


def main():
    args = sys.argv[1:]
    tol = 1e-12
    if "--tol" in args:
        tol = float(args[args.index("--tol") + 1])
        del args[args.index("--tol"):args.index("--tol") + 2]
    measure = "em"
    if "--measure" in args:
        measure = args[args.index("--measure") + 1]
        del args[args.index("--measure"):args.index("--measure") + 2]
    noise_files = []
    if "--noise" in args:
        k = args.index("--noise")
        noise_files = args[k + 1:]
        del args[k:]
    a, b = parse(args[0]), parse(args[1])
    noise = [parse(f) for f in noise_files]
    bad, worst, by_noise = 0, 0.0, 0
    if sorted(a) != sorted(b):
        print("different case sets: %d vs %d cases" % (len(a), len(b)))
        return 1
    for cid in sorted(a):
        x, y = a[cid], b[cid]
        problems = []
        if x["it"] != y["it"] or x["conv"] != y["conv"]:
            problems.append("iterations %d/%d converged %d/%d" % (x["it"], y["it"], x["conv"], y["conv"]))
        if (x["m"], x["n"]) != (y["m"], y["n"]):
            problems.append("sizes differ")
        else:
            d = differences(x, y, measure)
            worst = max(worst, d)
            spread = max([differences(x, r[cid], measure) for r in noise if cid in r] + [0.0])
            if d > tol and d <= 2.0 * spread:
                by_noise += 1
                print("%s: parameters differ by %.3g relative, within twice %.3g, the first build's own spread "
                      "over row orders" % (x["label"], d, spread))
            elif d > tol:
                problems.append("parameters differ by %.3g relative (own spread over row orders %.3g)" % (d, spread)
                                if noise else "parameters differ by %.3g relative" % d)
            if rel(x["delta"], y["delta"], 1e-30) > 1e-5:
                problems.append("delta %.9g vs %.9g" % (x["delta"], y["delta"]))
        if problems:
            bad += 1
            print("%s: %s" % (x["label"], "; ".join(problems)))
    iters = sum(c["it"] for c in a.values())
    print("em sweep: %d cases, %d differ (%d iterations in all; largest parameter difference %.3g relative, "
          "tolerance %.0e, measure %s%s)" % (len(a), bad, iters, worst, tol, measure,
                                             ", %d within twice the first build's own row-order spread" % by_noise
                                             if noise else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
