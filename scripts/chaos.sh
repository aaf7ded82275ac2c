#!/usr/bin/env bash
# A bounded fault drill over the real runtime: trains a team (unless
# runs/train/theta.bin exists), then SIGKILLs random agents (and with --sim the
# simulator) during a realtime evaluation and reports restarts, downtime, lost
# ledger entries (must be 0) and whether the equilibrium re-formed.
# Usage: scripts/chaos.sh [--sim] [--seconds S] [--kills K] [...imarl chaos flags]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
[ -f runs/train/theta.bin ] || target/release/imarl train
exec target/release/imarl chaos "$@"
