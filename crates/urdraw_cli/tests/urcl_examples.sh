#!/usr/bin/env bash
# URCL's examples, unmodified, against `urdraw sim-server`, all inside the caller's network
# namespace (URCL's servers bind every interface): brings up loopback, then for each example
# starts a fresh sim-server (with a cell as large as the arm's reach: the examples move where
# they like; fresh, because an example leaves the controller as it likes — rtde_client's
# speed slider anywhere, dashboard_example powered off), waits for its ports, runs the example
# from URCL's source root (their recipes are relative paths) with a time-out, and prints
# `EXAMPLE name exit=N` after its output. While URCL's `driver_example` (its full_driver.cpp:
# UrDriver, the core of UR's ROS 2 driver) runs, ur_rtde's receive interface records the arm's
# state into driver_states.jsonl (tests/browser/rtde_recorder.py, with PYTHON).
# usage: urcl_examples.sh URDRAW URCL_SRC URCL_BUILD PYTHON RECORDER
set -u
urdraw="$1"; src="$2"; build="$3"; python="$4"; recorder="$5"
log="$(pwd)/sim-server.log"
ip link set lo up
run() {
  local name="$1"; shift
  "$urdraw" sim-server --safety-box=-2,-2,-2,2,2,2 > "$log" 2>&1 &
  local server=$!
  for _ in $(seq 200); do
    [ "$(grep -c "listening on" "$log")" -ge 5 ] && break
    sleep 0.05
  done
  local recording=""
  if [ "$name" = driver_example ]; then
    "$python" "$recorder" 127.0.0.1 > driver_states.jsonl 2> recorder.log &
    recording=$!
    for _ in $(seq 100); do
      grep -q ready driver_states.jsonl 2>/dev/null && break
      sleep 0.05
    done
  fi
  (cd "$src" && timeout 90 stdbuf -oL -eL "$build/examples/$name" "$@" 2>&1)
  status=$?
  echo "EXAMPLE $name exit=$status"
  if [ -n "$recording" ]; then
    sleep 0.2
    kill "$recording"
    wait "$recording" 2>/dev/null
  fi
  kill "$server"
  wait "$server" 2>/dev/null
  sed "s/^/sim-server($name): /" "$log"
}
run rtde_client_example 127.0.0.1 2
run dashboard_example 127.0.0.1
run primary_pipeline_example 127.0.0.1 1
run send_script 127.0.0.1
run driver_example 127.0.0.1
# full_driver streams a servoj target every 2 ms from its own loop; on a loaded 2-core machine
# a target now and then comes a cycle late, and the sim-server, which steps to each target
# as it comes (it has no servoj lookahead filter yet), stops the arm for the acceleration
# (once in six full runs: 60.7 rad/s² at joint 6). One more try after such a stop; the test
# still fails if that one does too.
if [ "$status" -ne 0 ] && grep -q "protective stop: joint .* would accelerate" "$log"; then
  echo "EXAMPLE driver_example again: its first try ended in a protective stop for the acceleration"
  run driver_example 127.0.0.1
fi
exit 0
