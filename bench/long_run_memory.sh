#!/usr/bin/env bash
# Peak memory of a long simulated drawing (issue 14: a run's memory must not grow without
# bound): the 2,025-dot picture drawn by RR (about 54 minutes of robot time), with and
# without the report, under /usr/bin/time -v. Prints robot time, wall time and peak RSS.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
cargo build --release --quiet -p urdraw_cli
cargo run --release --quiet -p urdraw_bench --example photo -- --dots "$work/dots.png"
for extra in "--quiet" "--quiet --report $work/elsewhere.html"; do
  # shellcheck disable=SC2086
  /usr/bin/time -v target/release/urdraw draw image "$work/dots.png" --method rr \
    --out "$work/run" $extra >"$work/stdout" 2>"$work/time"
  rss=$(grep "Maximum resident" "$work/time" | awk '{print $NF}')
  wall=$(grep "Elapsed (wall" "$work/time" | awk '{print $NF}')
  robot=$(python3 -c "import json;print(round(json.load(open('$work/run/summary.json'))['runs'][0]['duration_s']))")
  lines=$(wc -l <"$work/run/rr/run.jsonl")
  echo "draw image dots.png --method rr --out DIR $extra: robot time ${robot} s, wall ${wall}, peak RSS $((rss / 1024)) MB, run.jsonl ${lines} lines"
done
/usr/bin/time -v target/release/urdraw report "$work/run" --out "$work/again.html" >/dev/null 2>"$work/time"
echo "urdraw report DIR: peak RSS $(( $(grep "Maximum resident" "$work/time" | awk '{print $NF}') / 1024 )) MB"
rm -rf "$work"
