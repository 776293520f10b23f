# Third-party UR clients (ur-rtde 1.6.5 from PyPI) against `urdraw sim-server`; prints one JSON object.
import sys, time, json
import rtde_receive, rtde_io, dashboard_client
host = sys.argv[1]
out = {}
r = rtde_receive.RTDEReceiveInterface(host)
out["q"] = r.getActualQ()
out["timestamp"] = r.getTimestamp()
out["robot_mode"] = r.getRobotMode()
out["safety_mode"] = r.getSafetyMode()
t0 = r.getTimestamp(); time.sleep(1.0); t1 = r.getTimestamp()
out["dt"] = t1 - t0
seen = set()
end = time.time() + 1.0
while time.time() < end:
    seen.add(r.getTimestamp()); time.sleep(0.0005)
out["distinct_per_s"] = len(seen)
r.disconnect()
io = rtde_io.RTDEIOInterface(host)
out["set_int"] = io.setInputIntRegister(18, 7)
out["set_double"] = io.setInputDoubleRegister(18, 2.5)
out["speed"] = io.setSpeedSlider(0.5)
time.sleep(0.1)
io.disconnect()
d = dashboard_client.DashboardClient(host)
d.connect()
out["polyscope"] = d.polyscopeVersion()
d.powerOn(); out["mode_after_power_on"] = d.robotmode()
d.brakeRelease(); out["mode_after_brake_release"] = d.robotmode()
d.play(); out["state_after_play"] = d.programState()
out["running"] = d.running()
d.stop(); out["state_after_stop"] = d.programState()
out["safety"] = d.safetymode()
out["remote"] = d.isInRemoteControl()
d.disconnect()
print(json.dumps(out))
