#!/usr/bin/env bash
# The servo stream's timing over loopback (issue 7): draws the default T with RR through
# `urdraw sim-server` and prints the distribution of intervals between consecutive servo
# steps as the controller executed them (from its recorded 500 Hz states), over the whole
# run and within legs, and what the server's control loop had to absorb from the host.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${WORK:-$(mktemp -d)}
cargo build --release --quiet -p urdraw_cli
target/release/urdraw sim-server --host 127.0.0.19 --clock-stats >/dev/null 2>"$work/server.err" &
server=$!
trap 'kill $server' EXIT
sleep 0.5
target/release/urdraw draw t --robot ur://127.0.0.19 --power-on --method rr --out "$work/run" --quiet >/dev/null
python3 - "$work/run/rr/run.jsonl" <<'PY'
import json, sys
ev = [json.loads(l) for l in open(sys.argv[1])]
def dist(name, times):
    d = sorted(round(b - a, 4) for a, b in zip(times, times[1:]))
    n = len(d)
    at_period = sum(1 for x in d if abs(x - 0.002) < 1e-6) / n
    print(f"{name}: {n} intervals, p50 {d[n//2]*1e3:.1f} ms, p90 {d[int(n*.9)]*1e3:.1f} ms, "
          f"p99 {d[int(n*.99)]*1e3:.1f} ms, max {d[-1]*1e3:.1f} ms; exactly one period: {at_period:.1%}")
states = [(e["t"], e["q"]) for e in ev if e["event"] == "state"]
dist("executed", [states[i][0] for i in range(1, len(states)) if states[i][1] != states[i - 1][1]])
# Within legs: drop the intervals that contain a waypoint (the queue drains at each one, so
# the next leg's first step comes a tick later). The server's control loop runs every tick's
# program step (see crates/urdraw_ur/src/clock.rs), so an interval over one period here is a
# tick whose target had not arrived: the client was late.
import bisect
waypoints = sorted(e["t"] for e in ev if e["event"] == "waypoint")
changed = [states[i][0] for i in range(1, len(states)) if states[i][1] != states[i - 1][1]]
inside = [(a, b) for a, b in zip(changed, changed[1:])
          if bisect.bisect_left(waypoints, a - 1e-9) == bisect.bisect_left(waypoints, b + 1e-9)]
d = sorted(round(b - a, 4) for a, b in inside)
n = len(d)
late = sum(1 for x in d if x > 0.0021)
print(f"executed within legs: {n} intervals, p50 {d[n//2]*1e3:.1f} ms, p99 {d[int(n*.99)]*1e3:.1f} ms, "
      f"max {d[-1]*1e3:.1f} ms; exactly one period: {sum(1 for x in d if abs(x - 0.002) < 1e-6) / n:.1%}; "
      f"{late} ticks without a new target")
PY
sleep 1.1
grep 'control loop' "$work/server.err" | tail -1 || echo "sim-server: the control loop absorbed nothing"
