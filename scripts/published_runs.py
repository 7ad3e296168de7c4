#!/usr/bin/env python3
"""The paper's 30 published runs as small plain files, read from the TensorBoard events that its
repository commits under Logs/.

    python3 scripts/published_runs.py REPO [--commit REV] [--out docs/reproduction/published]

REPO is a git checkout (or bare copy) of the paper's repository. The events of the chosen commit
are read with TensorBoard's own event-file reader (PyPI's `tensorboard`). For each run it writes
`<out>/<env>/<method>__seed-<s>/`:

- `episodes.csv`: per episode, the skill played (the tag of the episode's reward histogram), its
  return, the number of skills in force, the running log q(z|s), the Diverse1 and Diverse2
  metrics, the best return so far and the cumulative run time, as logged;
- `params.json`: every parameter the run's first event file stores as text, as logged, with the
  repository commit read, the folder it was read from, the commit that added that folder, and
  whether its Diverse tags were swapped;

and `<out>/index.json`: the repository commit read and the list of runs.

The published logger takes the Diverse metrics in the opposite order to the one its caller
passes them in, at the commits that made some of the runs (every naive and diverse2 run, and two
of the walker's reward runs): there the tag "Diverse1 episode diversity reward" holds the Diverse2
metric and the Diverse2 tag holds Diverse1's. This script tells which by the values (Diverse2 is
0 throughout for every method but diverse2, and for diverse2 a per-step sum of n distances between
actions in [-1, 1]^|A|, so never above n·2·sqrt(|A|), where Diverse1 sums 256 rewards an update),
swaps them back and records that it did.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tarfile
import tempfile

from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

# Our environment and method names for the published runs' folders in Logs/.
ENVS = {"Hopper": "hopper", "BipedalWalker": "bipedal-walker"}
RUNS = {
    "Hopper": {
        "baseline": "Baseline-15skills-seed{}",
        "naive": "Naive-1k-seed{}",
        "envinformed": "Reward-1k-seed{}",
        "diverse1": "Diverse1-0.7thresh-10w-1k-seed{}",
        "diverse2": "Diverse2-0.05thresh-1k-seed{}",
    },
    "BipedalWalker": {
        "baseline": "Baseline-15skills-seed{}",
        "naive": "Naive-1k-seed{}",
        "envinformed": "Reward-1k-seed{}",
        "diverse1": "Diverse1-1k-seed{}",
        "diverse2": "Diverse2-0.05thresh-1k-seed{}",
    },
}
SEEDS = [0, 1, 2]

D1_TAG = "Diverse1 episode diversity reward"
# The Diverse2 tag's name changed between the published commits.
D2_TAGS = ["Episode Diverse2 avg", "Episode Diverse2 total"]
SCALARS = {
    "Episode reward": "env_return",
    "Number of skills": "n_skills",
    "Running logq(z|s)": "running_log_q",
    "Max episode reward": "max_return",
    "Cumulative runtime": "cumulative_runtime_s",
}
COLUMNS = ["episode", "skill", "n_skills", "env_return", "max_return", "running_log_q", "diverse1", "diverse2",
           "cumulative_runtime_s"]


def git(repo, *args):
    return subprocess.run(["git", "-C", repo, *args], check=True, capture_output=True, text=True).stdout.strip()


def event_files(folder):
    files = [f for f in os.listdir(folder) if f.startswith("events.out.tfevents.")]
    # The writer numbers its files in the order it opened them: parameters first, then one
    # file per episode.
    return [os.path.join(folder, f) for f in sorted(files, key=lambda f: int(f.rsplit(".", 1)[1]))]


def scalar(value):
    """A logged scalar, in either of the two forms TensorBoard's writers store one."""
    if value.HasField("simple_value"):
        return value.simple_value
    return float(value.tensor.float_val[0])


def read_run(folder):
    params, episodes = {}, {}
    for path in event_files(folder):
        for event in EventFileLoader(path).Load():
            for value in event.summary.value:
                tag = value.tag
                if tag.endswith("/text_summary"):
                    params[tag[: -len("/text_summary")]] = value.tensor.string_val[0].decode()
                    continue
                column = SCALARS.get(tag) or {D1_TAG: "d1_tag", **{t: "d2_tag" for t in D2_TAGS}}.get(tag)
                if column:
                    episodes.setdefault(event.step, {})[column] = scalar(value)
                elif tag.isdigit():
                    # The histogram of the episode's reward is tagged with its skill; it has no step
                    # of its own, so it goes with the scalars of the same file.
                    episodes.setdefault("pending_skill", []).append(int(tag))
        skills = episodes.pop("pending_skill", [])
        if skills:
            steps = [s for s in episodes if isinstance(s, int) and "skill" not in episodes[s]]
            if len(skills) != 1 or len(steps) != 1:
                sys.exit(f"{path}: expected one episode and one skill, found steps {steps} and skills {skills}")
            episodes[steps[0]]["skill"] = skills[0]
    return params, [dict(episode=e, **episodes[e]) for e in sorted(episodes)]


def swapped(method, rows, actions):
    """Whether the Diverse1 tag holds Diverse2's values (see the module's doc)."""
    d1 = [r["d1_tag"] for r in rows]
    d2 = [r["d2_tag"] for r in rows]
    if method != "diverse2":
        # Diverse2 is 0 throughout for a method that does not compute it.
        if all(v == 0 for v in d1) and any(v != 0 for v in d2):
            return True
        if all(v == 0 for v in d2):
            return False
        sys.exit(f"cannot tell the Diverse tags apart in a {method} run")
    # Diverse2 sums, per step, n distances between actions in [-1, 1]^|A|, so it never leaves
    # [0, n·2·sqrt(|A|)]; Diverse1 sums 256 rewards an update, and leaves it.
    def bounded(values):
        return all(0 <= v <= r["n_skills"] * 2 * actions ** 0.5 for v, r in zip(values, rows))
    if bounded(d1) and not bounded(d2):
        return True
    if bounded(d2) and not bounded(d1):
        return False
    sys.exit("cannot tell the Diverse tags apart in a diverse2 run")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("repo")
    ap.add_argument("--commit", default="HEAD")
    ap.add_argument("--out", default="docs/reproduction/published")
    args = ap.parse_args()
    commit = git(args.repo, "rev-parse", args.commit + "^{commit}")
    with tempfile.TemporaryDirectory() as tmp:
        archive = os.path.join(tmp, "logs.tar")
        subprocess.run(["git", "-C", args.repo, "archive", "-o", archive, commit, "Logs"], check=True)
        with tarfile.open(archive) as t:
            t.extractall(tmp, filter="data")
        index = {"repository": "eric-z-lin/cs282-iterative-diverse-RL", "commit": commit, "runs": []}
        for env, runs in RUNS.items():
            for method, pattern in runs.items():
                for seed in SEEDS:
                    name = pattern.format(seed)
                    source = f"Logs/{env}/{name}"
                    params, rows = read_run(os.path.join(tmp, source))
                    if len(rows) != int(params["max_n_episodes"]) or any("skill" not in r for r in rows):
                        sys.exit(f"{source}: {len(rows)} episodes read, some without a skill")
                    swap = swapped(method, rows, int(params["n_actions"]))
                    for r in rows:
                        r["diverse1"], r["diverse2"] = (r["d2_tag"], r["d1_tag"]) if swap else (r["d1_tag"], r["d2_tag"])
                        r["n_skills"] = int(r["n_skills"])
                    added = git(args.repo, "log", "--diff-filter=A", "--format=%H", commit, "--", source).split()
                    out = os.path.join(args.out, ENVS[env], f"{method}__seed-{seed}")
                    os.makedirs(out, exist_ok=True)
                    with open(os.path.join(out, "episodes.csv"), "w", newline="") as f:
                        w = csv.writer(f, lineterminator="\n")
                        w.writerow(COLUMNS)
                        for r in rows:
                            w.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in COLUMNS])
                    record = {
                        "repository": index["repository"],
                        "commit": commit,
                        "source": source,
                        "added_in": added[-1] if added else None,
                        "diverse_tags_swapped": swap,
                        "params": params,
                    }
                    with open(os.path.join(out, "params.json"), "w") as f:
                        json.dump(record, f, indent=1, sort_keys=True)
                        f.write("\n")
                    index["runs"].append({"env": ENVS[env], "method": method, "seed": seed, "dir": os.path.relpath(out, args.out),
                                          "source": source, "diverse_tags_swapped": swap})
                    print(f"{source}: {len(rows)} episodes, final n {rows[-1]['n_skills']}, tags swapped: {swap}")
        with open(os.path.join(args.out, "index.json"), "w") as f:
            json.dump(index, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
