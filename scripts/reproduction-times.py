#!/usr/bin/env python3
"""Wall time of each committed reproduction run beside its published run's cumulative runtime.

    python3 scripts/reproduction-times.py [docs/reproduction]

Ours is read from each run's log.jsonl: a run that was stopped and resumed has one segment per
process, each with its own clock from 0, so the run's time is the sum, per segment, of the clock
at the round the next segment resumed from (the rounds after that checkpoint were trained again)
and the last segment's clock at its end. The published runs' time is the last episode's
`cumulative_runtime_s` in episodes.csv. Prints one Markdown table per environment.
"""

import csv
import json
import os
import statistics
import sys

METHODS = ["baseline", "naive", "envinformed", "diverse1", "diverse2"]
ENVS = {"hopper": "Hopper-v3", "bipedal-walker": "BipedalWalker-v3"}


def our_time(log_path):
    """(seconds, environment steps) of a finished run, or None if it has not finished."""
    segments = [[]]
    resumed_from = []
    end = None
    with open(log_path) as f:
        for line in f:
            row = json.loads(line)
            event = row.get("event")
            if event == "resume":
                segments.append([])
                resumed_from.append(row["env_steps"])
            elif event == "end":
                end = row
            elif "time_s" in row and "env_steps" in row:
                segments[-1].append((row["env_steps"], row["time_s"]))
    if end is None:
        return None
    total = 0.0
    for rows, steps in zip(segments, resumed_from):
        # The segment's clock at the checkpoint the next one resumed from.
        total += max((t for s, t in rows if s <= steps), default=0.0)
    return total + end["time_s"], end["env_steps"]


def published_time(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["cumulative_runtime_s"]), len(rows)


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "docs/reproduction"
    for env, title in ENVS.items():
        print(f"| {title} | seed | ours, minutes | ours, steps | published, minutes | ours / published |")
        print("|---|---|---|---|---|---|")
        for method in METHODS:
            ratios = []
            for seed in range(3):
                run = f"{method}__seed-{seed}"
                log = os.path.join(root, "runs", env, run, "log.jsonl")
                ours = our_time(log) if os.path.exists(log) else None
                pub, _ = published_time(os.path.join(root, "published", env, run, "episodes.csv"))
                if ours is None:
                    print(f"| {method} | {seed} | — | — | {pub / 60:.1f} | — |")
                    continue
                ratios.append(ours[0] / pub)
                print(f"| {method} | {seed} | {ours[0] / 60:.1f} | {ours[1]:,} | {pub / 60:.1f} | {ours[0] / pub:.2f} |")
            if len(ratios) > 1:
                print(f"| {method} | median | | | | {statistics.median(ratios):.2f} |")
        print()


if __name__ == "__main__":
    main()
