#!/usr/bin/env python3
"""The GPU backend's three speed targets, read from criterion's estimates of `cargo bench`.

    python3 scripts/device-verdict.py [CRITERION_DIR]     (default: target/criterion)

Reads the median time per iteration of each update benchmark (`update_runs/*` and
`update_burn/*`), turns it into updates per second with the benchmark's declared throughput, and
prints one line per target with the figures it rests on:

- at least 5,000 updates per second at P = 1 (gpu_stream_p1: an iteration's updates submitted
  together, then one wait);
- at least 5x burn's wgpu path (burn reads its losses back after each update, so it is set
  against gpu_p1, which waits for the device after each update as well; the streamed ratio is
  printed beside it);
- one P = 15 update in at most 3x the time of a P = 1 update (streamed, and waited for).

A benchmark that did not run is named as missing; the exit status is 0 only if all three pass.
"""

import json
import sys
from pathlib import Path


def rate(root: Path, group: str, name: str):
    """Updates per second of one benchmark from its median, or None when it did not run."""
    here = root / group / name / "new"
    try:
        median_ns = json.loads((here / "estimates.json").read_text())["median"]["point_estimate"]
        throughput = json.loads((here / "benchmark.json").read_text()).get("throughput") or {}
    except (OSError, KeyError, ValueError):
        return None
    per_iteration = throughput.get("Elements", 1)
    return per_iteration / (median_ns * 1e-9)


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
    r = {name: rate(root, "update_runs", name) for name in ["gpu_p1", "gpu_p15", "gpu_stream_p1", "gpu_stream_p15"]}
    r["burn_wgpu_p1"] = rate(root, "update_burn", "wgpu_p1")
    r["cpu_paper_sizes"] = rate(root, "update", "cpu_paper_sizes")

    def fmt(value) -> str:
        return "not measured" if value is None else f"{value:,.1f} updates/s"

    for name, value in r.items():
        print(f"{name}: {fmt(value)}")

    verdicts = []

    def target(what: str, passed, detail: str):
        verdicts.append(passed)
        mark = "missing" if passed is None else ("PASS" if passed else "FAIL")
        print(f"[{mark}] {what}: {detail}")

    s1 = r["gpu_stream_p1"]
    target(">= 5,000 updates/s at P = 1", None if s1 is None else s1 >= 5000, f"gpu_stream_p1 {fmt(s1)}")
    g1, burn = r["gpu_p1"], r["burn_wgpu_p1"]
    if g1 is None or burn is None:
        target(">= 5x burn's wgpu path", None, f"gpu_p1 {fmt(g1)}, burn wgpu_p1 {fmt(burn)}")
    else:
        streamed = f", streamed {s1 / burn:.1f}x" if s1 is not None else ""
        target(">= 5x burn's wgpu path", g1 / burn >= 5, f"gpu_p1 / burn wgpu_p1 = {g1 / burn:.1f}x{streamed}")
    # A P = 15 update trains 15 runs; its time against a P = 1 update's is the inverse ratio of
    # the rates.
    ratios = [(k, r[f"{k}_p1"] / r[f"{k}_p15"]) for k in ["gpu_stream", "gpu"] if r[f"{k}_p1"] and r[f"{k}_p15"]]
    if not ratios:
        target("P = 15 update <= 3x a P = 1 update", None, "gpu_p15 or gpu_stream_p15 missing")
    else:
        detail = ", ".join(f"{k}: {x:.2f}x" for k, x in ratios)
        target("P = 15 update <= 3x a P = 1 update", ratios[0][1] <= 3, detail)
    return 0 if all(v is True for v in verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
