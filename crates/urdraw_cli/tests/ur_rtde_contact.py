# ur-rtde 1.6.5 (PyPI, unmodified) against `urdraw sim-server --surface SPEC`: moveUntilContact,
# toolContact, getActualTCPForce and forceMode meet the surface. The surface is computed here
# from the SPEC as documented (the reference board's implied surface, 1 mm above its points,
# then offset and tilt), with numpy, not asked of urdraw. Prints one JSON object; the Rust
# test judges it.
#
# usage: ur_rtde_contact.py HOST BOARD_JSON SPEC   (BOARD_JSON: `urdraw paths --json`'s board)
import json
import math
import sys
import time

import numpy as np
import dashboard_client
import rtde_control
import rtde_receive

host, board, spec_text = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
spec = {"offset_mm": 0.0, "tilt_deg": 0.0, "tilt_axis_deg": 0.0}
for pair in filter(None, (p.strip() for p in spec_text.split(","))):
    k, v = pair.split("=")
    spec[k.strip()] = float(v)
PRESS = 1e-3
r0 = np.column_stack([board["x_axis"], board["y_axis"], board["normal"]])
o0 = np.array(board["origin_m"])
a = math.radians(spec["tilt_axis_deg"])
axis = np.array([math.cos(a), math.sin(a), 0.0])
k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
t = math.radians(spec["tilt_deg"])
r = r0 @ (np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * (k @ k))
o = o0 + r0[:, 2] * (PRESS + spec["offset_mm"] * 1e-3)
normal = r[:, 2]


def height_mm(tcp):
    """How far the pen tip (the TCP) is above the surface, mm."""
    return float(normal @ (np.array(tcp[:3]) - o)) * 1e3


out = {}
d = dashboard_client.DashboardClient(host)
d.connect()
d.powerOn()
d.brakeRelease()
c = rtde_control.RTDEControlInterface(host)
rc = rtde_receive.RTDEReceiveInterface(host)
down = [float(v) for v in -normal]

out["start_height_mm"] = height_mm(rc.getActualTCPPose())
out["force_before_n"] = float(np.linalg.norm(rc.getActualTCPForce()[:3]))


def tool_contact(direction):
    """ur_rtde reads toolContact's register without waiting for the program to write it (it
    treats the command as a real-time one, as getJointTorques): the first call returns what
    the register held before, a second one what tool_contact() wrote."""
    c.toolContact(direction)
    time.sleep(0.05)
    return c.toolContact(direction)


out["tool_contact_before"] = tool_contact(down + [0, 0, 0])

# moveUntilContact at 10 mm/s along the normal, into the surface.
t0 = time.time()
out["move_until_contact_ok"] = c.moveUntilContact([0.01 * v for v in down] + [0, 0, 0])
out["move_until_contact_secs"] = time.time() - t0
time.sleep(0.1)
out["contact_height_mm"] = height_mm(rc.getActualTCPPose())
out["force_at_contact_n"] = float(np.linalg.norm(rc.getActualTCPForce()[:3]))

# 2 mm further in: the pen's spring (0.5 N/mm) pushes back with 1 N, along the normal.
p = rc.getActualTCPPose()
pressed = [p[i] + 0.002 * down[i] for i in range(3)] + list(p[3:])
out["movel_in_ok"] = c.moveL(pressed, 0.01, 0.5)
time.sleep(0.1)
out["tool_contact_pressed"] = tool_contact(down + [0, 0, 0])
out["tool_contact_from_above"] = tool_contact([-v for v in down] + [0, 0, 0])
f = np.array(rc.getActualTCPForce()[:3])
out["force_pressed_n"] = float(np.linalg.norm(f))
out["force_pressed_along_normal_n"] = float(f @ normal)

# Back 3 mm above the surface, then force mode pushing 2 N along the normal for 3 s, its
# target resent every period as ur_rtde's examples do.
above = [p[i] - 0.003 * down[i] for i in range(3)] + list(p[3:])
c.moveL(above, 0.05, 0.5)
time.sleep(0.1)
wrench = [2.0 * v for v in down] + [0, 0, 0]
forces = []
start = time.time()
while time.time() - start < 3.0:
    t_start = c.initPeriod()
    c.forceMode([0, 0, 0, 0, 0, 0], [1, 1, 1, 0, 0, 0], wrench, 2, [0.05, 0.05, 0.05, 1, 1, 1])
    if time.time() - start > 2.0:
        forces.append(float(np.array(rc.getActualTCPForce()[:3]) @ normal))
    c.waitPeriod(t_start)
out["force_mode_forces_n"] = forces
out["force_mode_height_mm"] = height_mm(rc.getActualTCPPose())
out["force_mode_stop_ok"] = c.forceModeStop()
out["safety_mode"] = rc.getSafetyMode()
c.disconnect()
rc.disconnect()
d.disconnect()
print(json.dumps(out))
