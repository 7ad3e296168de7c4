#!/usr/bin/env bash
# The fine-tuning experiment of docs/finetune.md: skills pretrained without reward (baseline,
# 8 skills; diverse1, from 2), 3 seeds each; the best skill of each (5 selection episodes a
# skill) fine-tuned on the task's reward, with fresh critics, with fresh critics and the actor
# held for the first 1000 updates, and with the pretrained critics; the same budget from scratch.
# Small networks (64 units, batch 64) so the whole grid takes minutes on two cores. Runs that
# finished are kept; one stopped part way is trained again. Small files are copied to
# docs/finetune/ENV/runs/, the table and the figures to docs/finetune/ENV/.
#   bash scripts/finetune-experiment.sh [ENV [ROOT]]
# ENV: mountain-car (default; 200 pretraining episodes, 50 to fine-tune) or hopper (the mujoco
# build; 400 and 200). ROOT default /work/finetune-exp/ENV.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
env="${1:-mountain-car}"
root="${2:-/work/finetune-exp/$env}"
case $env in
    mountain-car) features=() pretrain=200 budget=50 ;;
    hopper) features=(--features mujoco) pretrain=400 budget=200 ;;
    *) echo "finetune-experiment: no experiment is set for '$env' (mountain-car or hopper)" >&2; exit 2 ;;
esac
mkdir -p "$root/bin"
cargo build --release --quiet "${features[@]}"
cp target/release/iterdiayn-gpu "$root/bin/"
# The binary finds MuJoCo's library beside itself (its run path starts at its own folder).
[ ${#features[@]} -eq 0 ] || cp -P .mujoco/lib/libmujoco.so* "$root/bin/"
bin="$root/bin/iterdiayn-gpu"
common=(--env "$env" --hidden 64 --batch 64 --device cpu --no-tensorboard)

finished() { [ -f "$1/checkpoint.safetensors" ] && grep -q '"event":"end"' "$1/log.jsonl" 2> /dev/null; }
fresh() { if ! finished "$1"; then rm -rf "$1"; return 0; fi; return 1; }

for seed in 0 1 2; do
    d="$root/pretrain/baseline__seed-$seed"
    if fresh "$d"; then
        nice -n 10 "$bin" train "${common[@]}" --method baseline --skills 8 --episodes $pretrain --seed $seed --out "$d"
    fi
    d="$root/pretrain/diverse1__seed-$seed"
    if fresh "$d"; then
        nice -n 10 "$bin" train "${common[@]}" --method diverse1 --episodes $pretrain --seed $seed --out "$d"
    fi
done
for seed in 0 1 2; do
    for method in baseline diverse1; do
        for arm in fresh delay pretrained; do
            d="$root/finetune/$method-best-${arm}__seed-$seed"
            [ $arm = fresh ] && d="$root/finetune/$method-best__seed-$seed"
            case $arm in
                fresh) start=(--critics fresh) ;;
                delay) start=(--critics fresh --actor-delay 1000) ;;
                pretrained) start=(--critics pretrained) ;;
            esac
            if fresh "$d"; then
                nice -n 10 "$bin" finetune "$root/pretrain/${method}__seed-$seed" --skill best --select-episodes 5 \
                    "${start[@]}" --episodes $budget --seed $seed --device cpu --no-tensorboard --out "$d"
            fi
        done
    done
    d="$root/finetune/scratch__seed-$seed"
    if fresh "$d"; then
        nice -n 10 "$bin" finetune "$root/pretrain/baseline__seed-$seed" --skill 0 --from-scratch \
            --episodes $budget --seed $seed --device cpu --no-tensorboard --out "$d"
    fi
done

# The small files of every run, then the table and the figures from them.
out="$repo/docs/finetune/$env"
for d in "$root"/pretrain/* "$root"/finetune/*; do
    to="$out/runs/$(basename "$(dirname "$d")")/$(basename "$d")"
    mkdir -p "$to"
    for f in config.toml provenance.toml metrics.csv schedule.csv log.jsonl; do
        cp "$d/$f" "$to/"
    done
done
"$bin" table "$out"/runs/pretrain/* "$out"/runs/finetune/* > "$out/table.md"
"$bin" plot "$out"/runs/finetune/* --smooth 5 --out "$out/figures" > /dev/null
rm -f "$out"/figures/*.svg
cat "$out/table.md"
