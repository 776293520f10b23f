#!/usr/bin/env bash
# How long headless Chromium takes to open the report of a ~2,000-stroke picture (issue 5's
# target: under 2 s), against an empty page (the browser's own start-up), five runs each.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${WORK:-$(mktemp -d)}
cargo build --release --quiet -p urdraw_cli
cargo build --release --quiet -p urdraw_bench --example photo
cargo run --release --quiet -p urdraw_bench --example photo -- --dots "$work/dots.png"
target/release/urdraw draw image "$work/dots.png" --method ik --report "$work/report.html" --quiet >/dev/null
echo '<html><body>empty</body></html>' > "$work/empty.html"
ls -l "$work/report.html" | awk '{print "report size: " $5 " bytes"}'
for page in empty.html report.html; do
  for i in 1 2 3 4 5; do
    /usr/bin/time -f "%e" chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
      --disable-background-networking --disable-component-update --disable-sync \
      --user-data-dir="$work/profile" --dump-dom "file://$work/$page" 2>&1 >/dev/null | tail -n 1
  done | sort -n | awk -v p="$page" '{a[NR]=$1} END {print p ": median " a[3] " s (min " a[1] ", max " a[5] ")"}'
done
