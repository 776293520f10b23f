#!/usr/bin/env bash
# Stroke ordering against vpype's `linesort` on the same strokes (issue 4).
#
# Plans the benchmarks' synthetic 1024×1024 photograph with `urdraw paths image`, hands the
# same strokes (shuffled, so that vpype cannot profit from our order) to vpype, and prints both
# pen-up lengths between strokes, in mm. Installs vpype from PyPI into bench/.venv.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${WORK:-$(mktemp -d)}
if [ ! -x bench/.venv/bin/vpype ]; then
  python3 -m venv bench/.venv
  bench/.venv/bin/pip install --quiet 'vpype==1.15.0'
fi
cargo build --release --quiet -p urdraw_cli
cargo build --release --quiet -p urdraw_bench --example photo
cargo run --release --quiet -p urdraw_bench --example photo -- "$work/photo.png"
target/release/urdraw paths image "$work/photo.png" --json "$work/plan.json" >/dev/null
python3 - "$work" <<'PY'
import json, math, random, sys
work = sys.argv[1]
plan = json.load(open(f"{work}/plan.json"))
strokes = [[(x * 1e3, y * 1e3) for x, y in s] for s in plan["strokes_m"]]
def pen_up(ss):
    return sum(math.dist(a[-1], b[0]) for a, b in zip(ss, ss[1:]))
print(f"strokes: {len(strokes)}")
print(f"urdraw (greedy + 2-opt + Or-opt) pen-up between strokes: {pen_up(strokes):.1f} mm")
for seed in range(5):
    random.seed(seed)
    shuffled = strokes[:]
    random.shuffle(shuffled)
    with open(f"{work}/strokes{seed}.svg", "w") as f:
        f.write('<svg xmlns="http://www.w3.org/2000/svg" width="200mm" height="200mm" viewBox="0 0 200 200">\n')
        for s in shuffled:
            f.write('<polyline fill="none" stroke="black" points="%s"/>\n' % " ".join(f"{x:.4f},{y:.4f}" for x, y in s))
        f.write("</svg>\n")
PY
# vpype's result depends on the input order: five shuffles, min / mean / max.
for variant in "linesort" "linesort --two-opt"; do
  vals=""
  for seed in 0 1 2 3 4; do
    # `stat` prints lengths in CSS pixels (1/96 in); convert to mm.
    px=$(bench/.venv/bin/vpype read -m "$work/strokes$seed.svg" $variant stat | awk '/Pen-up length/ {v=$NF} END {print v}')
    vals="$vals $px"
  done
  python3 -c "
v = [float(x) * 25.4 / 96 for x in '$vals'.split()]
print(f'vpype $variant pen-up between strokes: min {min(v):.1f}, mean {sum(v)/len(v):.1f}, max {max(v):.1f} mm')"
done
