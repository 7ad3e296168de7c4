#!/usr/bin/env python3
"""The paper's Tables 1 and 2 from the committed runs: ours, the published runs' and the printed
figure in each cell, then each figure's difference from the published runs with Welch's t.

    python3 scripts/reproduction-tables.py [--bin target/release/iterdiayn-gpu] [docs/reproduction]

Each run's figures come from `iterdiayn-gpu table RUN --csv` (ours from `runs/ENV/METHOD__seed-S`,
the published runs' from `published/ENV/METHOD__seed-S`), the printed ones from
`published/printed.csv`. Means are over the runs present, ± the sample standard deviation.
"""

import argparse
import csv
import math
import os
import statistics
import subprocess
import tempfile

METHODS = ["baseline", "naive", "envinformed", "diverse1", "diverse2"]
ENVS = {"hopper": "Table 1: Hopper-v3", "bipedal-walker": "Table 2: BipedalWalker-v3"}
FIGURES = [("top1", "Top-1"), ("top3", "Top-3"), ("average", "average")]


def run_figures(binary, run):
    """{skills, top1, top3, average} of one run directory, through `table --csv`."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "t.csv")
        subprocess.run([binary, "table", run, "--csv", out], check=True, capture_output=True)
        with open(out) as f:
            row = next(csv.DictReader(f))
    return {k: float(row[k]) for k in ["skills", "top1", "top3", "average"]}


def t_two_sided_p(t, df):
    """P(|T| > |t|) for Student's t with `df` degrees of freedom (Simpson's rule on the density)."""
    c = math.gamma((df + 1) / 2) / (math.sqrt(df * math.pi) * math.gamma(df / 2))
    density = lambda x: c * (1 + x * x / df) ** (-(df + 1) / 2)  # noqa: E731
    n, t = 2000, abs(t)
    h = t / n
    s = sum(density(i * h) * (1 if i in (0, n) else 4 if i % 2 else 2) for i in range(n + 1))
    return max(0.0, 1 - 2 * s * h / 3)


def welch(a, b):
    """(t, degrees of freedom, two-sided p) of mean(a) − mean(b), or None where it is undefined."""
    if len(a) < 2 or len(b) < 2:
        return None
    va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
    if va + vb == 0:
        return None
    t = (statistics.mean(a) - statistics.mean(b)) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return t, df, t_two_sided_p(t, df)


def number(x, digits=1, sign=False):
    """`x` with a typographic minus (and a plus where `sign`)."""
    text = f"{x:+.{digits}f}" if sign else f"{x:.{digits}f}"
    return text.replace("-", "\u2212")


def shown(values, digits=1):
    if not values:
        return "—"
    mean = number(statistics.mean(values), digits)
    if len(values) == 1:
        return mean
    return f"{mean} ± {statistics.stdev(values):.{digits}f}"


def tested(a, b):
    """mean(a) − mean(b) with Welch's (t, df, p), or a dash where it is undefined."""
    test = welch(a, b)
    if test is None:
        return "—"
    t, df, p = test
    shown_p = "< 0.01" if p < 0.01 else f"{p:.2f}"
    return f"{number(statistics.mean(a) - statistics.mean(b), sign=True)} ({number(t, 2)}, {df:.1f}, {shown_p})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default="docs/reproduction")
    parser.add_argument("--bin", default="target/release/iterdiayn-gpu")
    args = parser.parse_args()
    with open(os.path.join(args.root, "published", "printed.csv")) as f:
        printed = {(r["env"], r["method"]): r for r in csv.DictReader(f)}
    for env, title in ENVS.items():
        ours, published = {}, {}
        for method in METHODS:
            for side, root in [(ours, "runs"), (published, "published")]:
                side[method] = []
                for seed in range(3):
                    run = os.path.join(args.root, root, env, f"{method}__seed-{seed}")
                    if os.path.exists(os.path.join(run, "metrics.csv")) or os.path.exists(os.path.join(run, "episodes.csv")):
                        side[method].append(run_figures(args.bin, run))
        print(f"**{title}** (each cell: ours / the published runs' / the paper's printed figure)\n")
        print("| method | runs, ours | skills at the end, ours / published | Top-1 | Top-3 | average |")
        print("|---|---|---|---|---|---|")
        for method in METHODS:
            o, p, pr = ours[method], published[method], printed[(env, method)]
            cells = [method, str(len(o)), f"{shown([r['skills'] for r in o], 2)} / {shown([r['skills'] for r in p], 2)}"]
            for key, _ in FIGURES:
                cells.append(f"{shown([r[key] for r in o])} / {shown([r[key] for r in p])} / {number(float(pr[key]))}")
            print("| " + " | ".join(cells) + " |")
        print()
        print("| method | " + " | ".join(f"{name}: ours − published (Welch t, df, p)" for _, name in FIGURES) + " |")
        print("|---|" + "---|" * len(FIGURES))
        for method in METHODS:
            o, p = ours[method], published[method]
            cells = [method]
            for key, _ in FIGURES:
                cells.append(tested([r[key] for r in o], [r[key] for r in p]))
            print("| " + " | ".join(cells) + " |")
        print()
        # The paper's claim: the iterative methods' average above the baseline's.
        print("| method | average − the baseline's, ours (Welch t, df, p) | the same, published |")
        print("|---|---|---|")
        for method in METHODS[1:]:
            cells = [method]
            for side in [ours, published]:
                cells.append(tested([r["average"] for r in side[method]], [r["average"] for r in side["baseline"]]))
            print("| " + " | ".join(cells) + " |")
        iterative = {id(side): [r["average"] for m in METHODS[1:] for r in side[m]] for side in [ours, published]}
        cells = ["all four, pooled"]
        for side in [ours, published]:
            cells.append(tested(iterative[id(side)], [r["average"] for r in side["baseline"]]))
        print("| " + " | ".join(cells) + " |")
        print()


if __name__ == "__main__":
    main()
