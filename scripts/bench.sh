#!/usr/bin/env bash
# The performance benchmarks: builds everything in release, then
# runs imarl-bench, which prints a table (key, value, target, met?) and writes
# target/bench/bench.json. Results and how to read them: BENCHMARKS.md.
# Usage: scripts/bench.sh [--quick] [--only decision,ipc,fanout,train,scaling,rss,record,hosts]
# --quick takes about a minute on a 2-core machine; the full run a few minutes.
# Exit code 0 even when a target is missed; non-zero when a measurement failed.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins --quiet
mkdir -p target/bench
exec target/release/imarl-bench --out target/bench/bench.json "$@"
