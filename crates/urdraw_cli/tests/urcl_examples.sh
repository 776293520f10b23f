#!/usr/bin/env bash
# URCL's examples, unmodified, against `urdraw sim-server`, all inside the caller's network
# namespace (URCL's servers bind every interface): brings up loopback, then for each example
# starts a fresh sim-server (with a cell as large as the arm's reach: the examples move where
# they like; fresh, because an example leaves the controller as it likes — rtde_client's
# speed slider anywhere, dashboard_example powered off), waits for its ports, runs the example
# from URCL's source root (their recipes are relative paths) with a time-out, and prints
# `EXAMPLE name exit=N` after its output.
# usage: urcl_examples.sh URDRAW URCL_SRC URCL_BUILD
set -u
urdraw="$1"; src="$2"; build="$3"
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
  (cd "$src" && timeout 30 stdbuf -oL -eL "$build/examples/$name" "$@" 2>&1)
  echo "EXAMPLE $name exit=$?"
  kill "$server"
  wait "$server" 2>/dev/null
  sed "s/^/sim-server($name): /" "$log"
}
run rtde_client_example 127.0.0.1 2
run dashboard_example 127.0.0.1
run primary_pipeline_example 127.0.0.1 1
run send_script 127.0.0.1
exit 0
