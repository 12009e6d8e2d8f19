#!/usr/bin/python3
"""Summary of bench/run_em_bench.sh's rounds: each figure's best over the rounds.

Reads the `em_round key=value ...` line of each round's output (bench_em.cpp prints it) and
prints one line per round and the best-of-rounds table with the issue 17 targets, and the
median -O3 / native ratio of the rounds' ABBA quads (`em_abba` lines: the two builds head to
head, native, -O3, -O3, native). Times are
the smallest, rates (GEMM, exp) the largest over the rounds: on a shared machine a run is
only ever slowed down by others, so the best is the closest to the machine's own speed.
Usage: em_bench_summary.py ROUND_OUTPUT...
"""
import sys


def fields(line):
    return dict(kv.split("=", 1) for kv in line.split()[1:])


def parse(path):
    """The round's em_round fields, with its ABBA quads (a list of em_abba fields) as "abba"."""
    row, abba = None, []
    with open(path) as f:
        for line in f:
            if line.startswith("em_round "):
                row = fields(line)
            elif line.startswith("em_abba "):
                abba.append(fields(line))
    if row is None:
        raise SystemExit(f"{path}: no em_round line (the round failed?)")
    row["abba"] = abba
    return row


def abba_ratio(q):
    """-O3 / native of one quad native, -O3, -O3, native: a linear drift of the machine's speed
    over the quad weighs on both sums alike."""
    return (float(q["o3_1_ms"]) + float(q["o3_2_ms"])) / (float(q["native1_ms"]) + float(q["native2_ms"]))


def median(values):
    v = sorted(values)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def bound_ms(mflop, mexp, gflops, mexp_per_s):
    """The arithmetic lower bound [ms]: the FLOPs at the GEMM rate plus the exps at the exp rate."""
    return mflop / gflops + 1e3 * mexp / mexp_per_s


def main(paths):
    rows = [parse(p) for p in paths]
    num = lambda r, k: float(r[k])
    print(f"\nEM benchmark, {len(rows)} round(s): per round (ms per iteration; GEMM GFLOP/s, exp M/s of the "
          "faster build, which the bound uses)")
    print(f"{'round':>5} {'-O3':>7} {'native':>7} {'sklearn':>8} {'opencv':>8} {'GEMM':>6} {'exp':>6} "
          f"{'bound':>6} {'O3/bound':>8} {'sk/O3':>6}")
    for i, r in enumerate(rows, 1):
        g, e = max(num(r, "native_gemm_gflops"), num(r, "o3_gemm_gflops")), max(num(r, "native_exp_mps"), num(r, "o3_exp_mps"))
        b = bound_ms(num(r, "mflop"), num(r, "mexp"), g, e)
        print(f"{i:>5} {num(r, 'o3_ms'):7.3f} {num(r, 'native_ms'):7.3f} {num(r, 'sklearn_ms'):8.2f} "
              f"{num(r, 'opencv_ms'):8.1f} {g:6.2f} {e:6.0f} {b:6.3f} {num(r, 'o3_ms') / b:8.2f} "
              f"{num(r, 'sklearn_ms') / num(r, 'o3_ms'):6.1f}")
    best = lambda k: min(num(r, k) for r in rows)
    rate = lambda *ks: max(num(r, k) for r in rows for k in ks)
    o3, nat, sk, cv = best("o3_ms"), best("native_ms"), best("sklearn_ms"), best("opencv_ms")
    g, e = rate("native_gemm_gflops", "o3_gemm_gflops"), rate("native_exp_mps", "o3_exp_mps")
    b = bound_ms(num(rows[0], "mflop"), num(rows[0], "mexp"), g, e)
    k = rows[0]["kernel"]
    flags = rows[0].get("native_flags", "-march=native")  # the second build's flags, commas for spaces
    print(f"best of the rounds: -O3 [{k}] {o3:.3f} ms, {flags} [{rows[0]['native_kernel']}] {nat:.3f} ms, "
          f"scikit-learn {sk:.2f} ms, OpenCV {cv:.1f} ms; bound {b:.3f} ms at GEMM {g:.2f} GFLOP/s, exp {e:.0f} M/s")
    print(f"  -O3: topo_em/bound {o3 / b:.2f} (target <= 1.5), sklearn/topo_em {sk / o3:.1f} (>= 25), "
          f"opencv/topo_em {cv / o3:.1f}, -O3/native {o3 / nat:.3f} (<= 1)")
    ratios = [abba_ratio(q) for r in rows for q in r["abba"]]
    abba = ""
    if ratios:
        m = median(ratios)
        print(f"  -O3/native head to head: median {m:.3f} of {len(ratios)} ABBA quads (range {min(ratios):.3f}-"
              f"{max(ratios):.3f}; {sum(x <= 1.0 for x in ratios)} of {len(ratios)} <= 1)")
        abba = f" abba_median={m:.4f} abba_quads={len(ratios)}"
    print(f"em_best o3_ms={o3:.3f} native_ms={nat:.3f} sklearn_ms={sk:.3f} opencv_ms={cv:.3f} bound_ms={b:.3f} "
          f"kernel={k} native_flags={flags} gemm_gflops={g:.2f} exp_mps={e:.0f}{abba}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    main(sys.argv[1:])
