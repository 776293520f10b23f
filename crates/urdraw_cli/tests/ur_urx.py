# urx 0.11.0 (PyPI) against `urdraw sim-server`: getj() on 30002, the realtime monitor on 30003,
# a program sent with send_program moving the robot. Prints one JSON object.
import json, logging, sys, time
logging.basicConfig(level=logging.ERROR)
import dashboard_client
import urx

host = sys.argv[1]
target = [float(x) for x in sys.argv[2].split(",")]
out = {}
d = dashboard_client.DashboardClient(host)
d.connect()
d.powerOn()
d.brakeRelease()
r = urx.Robot(host, use_rt=True)
time.sleep(0.5)
out["getj"] = list(r.getj())
out["rt_q"] = list(r.rtmon.q_actual(wait=True))
program = "def urdraw_test():\n  movej([%s], a=1.0, v=0.5)\n  textmsg(\"done\")\nend\n" % ",".join(repr(x) for x in target)
r.send_program(program)
deadline = time.time() + 10
while time.time() < deadline:
    q = list(r.getj())
    if max(abs(a - b) for a, b in zip(q, target)) < 1e-6:
        break
    time.sleep(0.05)
out["after_program"] = list(r.getj())
out["rt_after"] = list(r.rtmon.q_actual(wait=True))
r.close()
print(json.dumps(out))
