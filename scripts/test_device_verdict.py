#!/usr/bin/env python3
"""Tests of scripts/device-verdict.py on criterion folders made here, as criterion 0.5 lays them
out (`GROUP/NAME/new/estimates.json` with the median in ns per iteration, and
`benchmark.json` with the elements each iteration counts).

    python3 scripts/test_device_verdict.py
"""

import json
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

SCRIPT = Path(__file__).with_name("device-verdict.py")


def bench(root: Path, group: str, name: str, median_s: float, elements: int = 1):
    """One benchmark's estimates: `elements` updates per iteration of `median_s` seconds."""
    here = root / group / name / "new"
    here.mkdir(parents=True)
    (here / "estimates.json").write_text(json.dumps({"median": {"point_estimate": median_s * 1e9}}))
    (here / "benchmark.json").write_text(json.dumps({"throughput": {"Elements": elements}}))


def verdict(root: Path):
    out = subprocess.run([sys.executable, str(SCRIPT), str(root)], capture_output=True, text=True)
    return out.returncode, out.stdout


class Verdict(unittest.TestCase):
    def test_all_three_pass(self):
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            # 16 updates in 2 ms: 8,000 updates/s streamed; 4,000/s waited for; burn 500/s.
            bench(root, "update_runs", "gpu_stream_p1", 2e-3, 16)
            bench(root, "update_runs", "gpu_p1", 250e-6)
            bench(root, "update_runs", "gpu_stream_p15", 5e-3, 16)
            bench(root, "update_runs", "gpu_p15", 600e-6)
            bench(root, "update_burn", "wgpu_p1", 2e-3)
            code, out = verdict(root)
            self.assertEqual(code, 0, out)
            self.assertIn("gpu_stream_p1: 8,000.0 updates/s", out)
            self.assertIn("[PASS] >= 5x burn's wgpu path: gpu_p1 / burn wgpu_p1 = 8.0x, streamed 16.0x", out)
            self.assertIn("[PASS] P = 15 update <= 3x a P = 1 update: gpu_stream: 2.50x, gpu: 2.40x", out)

    def test_each_target_can_fail(self):
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            bench(root, "update_runs", "gpu_stream_p1", 4e-3, 16)  # 4,000 updates/s
            bench(root, "update_runs", "gpu_p1", 500e-6)
            bench(root, "update_runs", "gpu_stream_p15", 16e-3, 16)  # 4x the time of P = 1
            bench(root, "update_runs", "gpu_p15", 2e-3)
            bench(root, "update_burn", "wgpu_p1", 1e-3)  # ours only 2x
            code, out = verdict(root)
            self.assertEqual(code, 1, out)
            self.assertEqual(out.count("[FAIL]"), 3, out)

    def test_missing_benchmarks_are_named_and_fail_the_verdict(self):
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            bench(root, "update_runs", "gpu_stream_p1", 2e-3, 16)
            code, out = verdict(root)
            self.assertEqual(code, 1, out)
            self.assertIn("[PASS] >= 5,000 updates/s at P = 1", out)
            self.assertIn("burn_wgpu_p1: not measured", out)
            self.assertEqual(out.count("[missing]"), 2, out)


if __name__ == "__main__":
    unittest.main()
