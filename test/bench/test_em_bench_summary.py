"""Tests of bench/em_bench_summary.py: the EM benchmark's best-of-rounds summary (issue 17).

Run: /usr/bin/python3 test/bench/test_em_bench_summary.py
"""
import contextlib
import io
import os
import sys
import tempfile
import unittest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "test"))
import pyunit_main  # noqa: E402  (test/pyunit_main.py)
sys.path.insert(0, os.path.join(REPO, "bench"))
import em_bench_summary  # noqa: E402


def round_line(o3, native, sk, cv, o3_gemm, o3_exp, nat_gemm, nat_exp):
    return (f"some table line\nem_round o3_ms={o3} native_ms={native} sklearn_ms={sk} opencv_ms={cv} "
            f"o3_gemm_gflops={o3_gemm} o3_exp_mps={o3_exp} native_gemm_gflops={nat_gemm} "
            f"native_exp_mps={nat_exp} mflop=50.0 mexp=0.8000 kernel=avx2 native_kernel=avx2\n")


class EmBenchSummaryTest(unittest.TestCase):
    def summarise(self, *rounds):
        with tempfile.TemporaryDirectory() as d:
            paths = []
            for i, text in enumerate(rounds):
                paths.append(os.path.join(d, f"round_{i}.txt"))
                with open(paths[-1], "w") as f:
                    f.write(text)
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                em_bench_summary.main(paths)
        best = [l for l in out.getvalue().splitlines() if l.startswith("em_best ")]
        self.assertEqual(len(best), 1)
        return dict(kv.split("=", 1) for kv in best[0].split()[1:])

    def test_bound_is_flops_at_gemm_rate_plus_exps_at_exp_rate(self):
        # 50 MFLOP at 25 GFLOP/s = 2 ms; 0.8 M exp at 1000 M/s = 0.8 ms.
        self.assertAlmostEqual(em_bench_summary.bound_ms(50.0, 0.8, 25.0, 1000.0), 2.8, places=12)

    def test_each_figure_is_its_best_over_the_rounds(self):
        best = self.summarise(round_line(5.0, 3.5, 110.0, 560.0, 9.0, 600.0, 20.0, 1000.0),
                              round_line(3.6, 4.9, 100.0, 600.0, 13.0, 1100.0, 25.0, 900.0))
        self.assertEqual(float(best["o3_ms"]), 3.6)
        self.assertEqual(float(best["native_ms"]), 3.5)
        self.assertEqual(float(best["sklearn_ms"]), 100.0)
        self.assertEqual(float(best["opencv_ms"]), 560.0)
        # Rates: the largest of either build in any round (25 GFLOP/s, 1100 M exp/s):
        # 50 / 25 + 800 / 1100 = 2.727 ms.
        self.assertEqual(float(best["gemm_gflops"]), 25.0)
        self.assertEqual(float(best["exp_mps"]), 1100.0)
        self.assertAlmostEqual(float(best["bound_ms"]), 2.0 + 800.0 / 1100.0, places=3)

    def test_abba_ratio_and_median(self):
        # (3 + 5) / (2 + 6) = 1; median of {0.5, 1.0, 2.0} = 1.0, of {0.5, 1.0, 2.0, 3.0} = 1.5.
        q = {"native1_ms": "2", "o3_1_ms": "3", "o3_2_ms": "5", "native2_ms": "6"}
        self.assertEqual(em_bench_summary.abba_ratio(q), 1.0)
        self.assertEqual(em_bench_summary.median([2.0, 0.5, 1.0]), 1.0)
        self.assertEqual(em_bench_summary.median([3.0, 0.5, 2.0, 1.0]), 1.5)

    def test_the_head_to_head_figure_is_the_median_over_every_rounds_quads(self):
        quad = lambda n1, o1, o2, n2: f"em_abba native1_ms={n1} o3_1_ms={o1} o3_2_ms={o2} native2_ms={n2}\n"
        line = round_line(5.0, 3.5, 110.0, 560.0, 9.0, 600.0, 20.0, 1000.0)
        # Quad ratios: 7/8 = 0.875, 8/8 = 1.0 (round 1); 12/8 = 1.5 (round 2): median 1.0.
        best = self.summarise(quad(4, 3, 4, 4) + quad(4, 4, 4, 4) + line, quad(4, 6, 6, 4) + line)
        self.assertEqual(float(best["abba_median"]), 1.0)
        self.assertEqual(int(best["abba_quads"]), 3)
        # Rounds without quads (an older run's files): no head-to-head figure, the rest as before.
        self.assertNotIn("abba_median", self.summarise(line))

    def test_a_round_without_its_line_is_an_error(self):
        with self.assertRaises(SystemExit):
            self.summarise(round_line(5.0, 3.5, 110.0, 560.0, 9.0, 600.0, 20.0, 1000.0), "the round crashed\n")


if __name__ == "__main__":
    sys.exit(pyunit_main.run(__name__, "test_em_bench_summary", sys.argv))
