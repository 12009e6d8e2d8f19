#!/usr/bin/python3
"""Compares two outputs of em_sweep (bench/em_sweep.cpp): same cases, same iteration counts and
convergence flags, and the parameters equal to TOL relative (default 1e-12).

Relative is normwise, per parameter: the weight vector, each state's mean vector and each
state's covariance matrix, ||a - b||_max / ||a||_max (the usual relative error of a vector or
matrix: an off-diagonal covariance of 1e-20 next to variances of 1 is compared at the scale of
the matrix, not at its own); the log-likelihood relative to itself. delta is summed in float
(em.h): it is compared to 1e-5 relative.

Usage: compare_em_sweep.py A.txt B.txt [--tol 1e-12]   exit 0 when all agree, 1 otherwise.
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
            delta = float(rest[i - 3])
            j, k = rest.index("mu"), rest.index("R")
            m, n = int(head["m"]), int(head["n"])
            mu = [float(v) for v in rest[j + 1:k]]
            cov = [float(v) for v in rest[k + 1:]]
            tri = m * (m + 1) // 2
            cases[int(head["case"])] = {
                "it": int(head["it"]), "conv": int(head["conv"]), "delta": delta, "ll": ll,
                "blocks": [[float(v) for v in rest[i + 1:j]]] + [mu[s * m:(s + 1) * m] for s in range(n)] +
                          [cov[s * tri:(s + 1) * tri] for s in range(n)],
                "label": " ".join(tok[0:10]),
            }
    return cases


def rel(a, b, floor):
    return abs(a - b) / max(abs(a), abs(b), floor, 1e-300)


def normwise(a, b):
    scale = max([abs(v) for v in a] + [abs(v) for v in b] + [1e-300])
    return max(abs(p - q) for p, q in zip(a, b)) / scale


def main():
    args = sys.argv[1:]
    tol = 1e-12
    if "--tol" in args:
        tol = float(args[args.index("--tol") + 1])
        del args[args.index("--tol"):args.index("--tol") + 2]
    a, b = parse(args[0]), parse(args[1])
    bad, worst = 0, 0.0
    if sorted(a) != sorted(b):
        print("different case sets: %d vs %d cases" % (len(a), len(b)))
        return 1
    for cid in sorted(a):
        x, y = a[cid], b[cid]
        problems = []
        if x["it"] != y["it"] or x["conv"] != y["conv"]:
            problems.append("iterations %d/%d converged %d/%d" % (x["it"], y["it"], x["conv"], y["conv"]))
        if [len(v) for v in x["blocks"]] != [len(v) for v in y["blocks"]]:
            problems.append("sizes differ")
        else:
            d = max([normwise(p, q) for p, q in zip(x["blocks"], y["blocks"])] + [rel(x["ll"], y["ll"], 0.0)])
            worst = max(worst, d)
            if d > tol:
                problems.append("parameters differ by %.3g relative" % d)
            if rel(x["delta"], y["delta"], 1e-30) > 1e-5:
                problems.append("delta %.9g vs %.9g" % (x["delta"], y["delta"]))
        if problems:
            bad += 1
            print("%s: %s" % (x["label"], "; ".join(problems)))
    iters = sum(c["it"] for c in a.values())
    print("em sweep: %d cases, %d differ (%d iterations in all; largest parameter difference %.3g relative, "
          "tolerance %.0e)" % (len(a), bad, iters, worst, tol))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
