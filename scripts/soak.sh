#!/usr/bin/env bash
# A soak (not in CI): a realtime evaluation of SECONDS (default 600) with an
# agent SIGKILLed every few seconds (`imarl chaos`), sampling the resident
# memory of the supervisor and of the simulator every 10 s. Prints the samples,
# each one's least-squares slope (KiB per minute), the drill's report, and
# checks that nothing was lost and /dev/shm holds nothing of the run after it.
# Usage: scripts/soak.sh [SECONDS] [OUT]       (nice it on a shared machine)
#        IMARL=path/to/imarl scripts/soak.sh …  (use that build, skip cargo build)
#        KILL_EVERY=S                           (seconds between kills, default 4)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
out=${2:-runs/soak}
every=${KILL_EVERY:-4}
if [ -z "${IMARL:-}" ]; then
  cargo build --release --quiet
  IMARL=target/release/imarl
fi
[ -f runs/train/theta.bin ] || "$IMARL" train
mkdir -p "$out"
rm -f "$out/rss.tsv" "$out/processes.json"
kills=$(( seconds / every ))
"$IMARL" chaos --seconds "$seconds" --kills "$kills" --tick-hz 200 \
  --out "$out" > "$out/chaos.txt" &
drill=$!

rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo ""; }
start=$(date +%s)
printf 'second\tsupervisor_kb\tsim_kb\n' > "$out/rss.tsv"
while kill -0 "$drill" 2>/dev/null; do
  sleep 10
  [ -f "$out/processes.json" ] || continue
  sup=$(sed -n 's/.*"supervisor": *\([0-9]*\).*/\1/p' "$out/processes.json" | head -1)
  sim=$(tr -d '\n ' < "$out/processes.json" | sed -n 's/.*"pid":\([0-9]*\),"restarts":[0-9]*,"robot":null,"role":"sim".*/\1/p')
  [ -n "$sim" ] || sim=$(tr -d '\n ' < "$out/processes.json" | sed -n 's/.*"role":"sim","robot":null,"pid":\([0-9]*\).*/\1/p')
  s=$(rss_kb "${sup:-0}"); m=$(rss_kb "${sim:-0}")
  [ -n "$s" ] && [ -n "$m" ] && printf '%s\t%s\t%s\n' "$(( $(date +%s) - start ))" "$s" "$m" >> "$out/rss.tsv"
done
status=0
wait "$drill" || status=$?
cat "$out/rss.tsv"
# Least-squares slope of each column against time, KiB per minute, over the
# samples after the first minute (start-up fills caches first).
awk -F'\t' 'NR > 1 && $1 >= 60 { n++; x += $1; xx += $1 * $1; for (c = 2; c <= 3; c++) { y[c] += $c; xy[c] += $1 * $c } }
  END { if (n < 2) { print "too few samples for a slope"; exit }
        d = n * xx - x * x
        printf "rss slope: supervisor %.1f KiB/min, simulator %.1f KiB/min (%d samples)\n",
          60 * (n * xy[2] - x * y[2]) / d, 60 * (n * xy[3] - x * y[3]) / d, n }' "$out/rss.tsv"
cat "$out/chaos.txt"
prefix=$(sed -n 's/.*"prefix": *"\([^"]*\)".*/\1/p' "$out/run.json")
left=$(ls /dev/shm | grep -c "^$prefix" || true)
echo "left in /dev/shm: $left"
[ "$left" -eq 0 ] && [ "$status" -eq 0 ] && grep -q "lost ledger entries    0" "$out/chaos.txt"
