#!/usr/bin/env bash
# Our CPU update against the same update in PyTorch (benches/peers/torch_diayn_update.py),
# alternated ROUNDS times in one run so that both see the same machine; prints each pair and the
# ratio of the medians. Our benchmark trains on BipedalWalker (24 observations, 4 actions) before
# it times the update, so the peer runs at those sizes too. Needs `pip install torch`.
#   bash scripts/bench-vs-torch.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-5}"
peer=benches/peers/torch_diayn_update.py
cargo bench --bench throughput --no-run >/dev/null 2>&1
ours=() theirs=()
for i in $(seq "$rounds"); do
    o=$(cargo bench --bench throughput -- update/cpu_paper_sizes 2>/dev/null | awk '/thrpt:/ {print $4; exit}')
    t=$(python3 "$peer" --obs 24 --act 4 | sed -E 's/.*: ([0-9.]+) updates\/s/\1/')
    echo "round $i: ours $o updates/s, torch $t updates/s"
    ours+=("$o") theirs+=("$t")
done
python3 - "${ours[*]}" "${theirs[*]}" <<'PY'
import statistics, sys
o = [float(x) for x in sys.argv[1].split()]
t = [float(x) for x in sys.argv[2].split()]
mo, mt = statistics.median(o), statistics.median(t)
print(f"median: ours {mo:.1f}, torch {mt:.1f} updates/s; ratio {mo / mt:.2f}")
print("per round ratios: " + ", ".join(f"{a / b:.2f}" for a, b in zip(o, t)))
PY
