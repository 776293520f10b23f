# ur-rtde 1.6.5's RTDEControlInterface (from PyPI, unmodified) against `urdraw sim-server`: it
# uploads its own 1,175-line URScript control program and drives the arm through RTDE
# registers. Prints one JSON object of what it measured; the Rust test judges it.
import sys, time, json, math
import rtde_control, rtde_receive, dashboard_client

host = sys.argv[1]
out = {}

d = dashboard_client.DashboardClient(host)
d.connect()
d.powerOn()
d.brakeRelease()

t0 = time.time()
c = rtde_control.RTDEControlInterface(host)
out["construct_secs"] = time.time() - t0
r = rtde_receive.RTDEReceiveInterface(host)
out["running_after_construct"] = c.isProgramRunning()


def joint_error(target):
    time.sleep(0.05)  # a few RTDE packages after the move's end
    q = r.getActualQ()
    return max(abs(a - b) for a, b in zip(q, target))


def tcp_error_m(target):
    time.sleep(0.05)
    p = r.getActualTCPPose()
    return math.dist(p[:3], target[:3])


# moveJ to a joint target.
q0 = r.getActualQ()
q1 = list(q0)
q1[0] += 0.3
q1[2] -= 0.2
out["movej_ok"] = c.moveJ(q1, 1.0, 1.0)
out["movej_joint_error"] = joint_error(q1)

# moveL 5 cm along base z.
p0 = r.getActualTCPPose()
p1 = list(p0)
p1[2] += 0.05
out["movel_ok"] = c.moveL(p1, 0.1, 0.5)
out["movel_tcp_error_m"] = tcp_error_m(p1)
# getInverseKinematics of the pose reached: the joints the arm is at.
q_ik = c.getInverseKinematics(p1, r.getActualQ())
out["ik_joint_error"] = max(abs(a - b) for a, b in zip(q_ik, r.getActualQ()))

# A 2 s servoJ stream at 500 Hz: joint 1 sweeps 0.1 rad and back (a cosine).
q_start = r.getActualQ()
steps = 1000
dt = 0.002
sent = []
lag = []
for k in range(steps + 1):
    t_start = c.initPeriod()
    q = list(q_start)
    q[0] = q_start[0] + 0.05 * (1 - math.cos(2 * math.pi * k / steps))
    sent.append(q)
    c.servoJ(q, 0.5, 0.5, dt, 0.1, 300)
    c.waitPeriod(t_start)
    if k % 100 == 50:
        # The arm lags the stream by about the lookahead time: how far, mid-stream.
        lag.append(abs(r.getActualQ()[0] - q[0]))
# The stream holds its last target for 0.5 s: the arm settles on it.
for k in range(250):
    t_start = c.initPeriod()
    c.servoJ(sent[-1], 0.5, 0.5, dt, 0.1, 300)
    c.waitPeriod(t_start)
out["servoj_commands"] = len(sent) + 250
out["servoj_joint_error"] = joint_error(sent[-1])
out["servoj_lag_max"] = max(lag)
c.servoStop(2.0)

# speedJ for 1 s, then speedStop (how ur_rtde stops a speedJ): the wrist turned at the
# commanded speed, and came to rest. How long it turned is read off the controller's clock
# (RTDE's timestamp), which a loaded host slows: a second of the script's is less of the
# controller's then.
q_before = r.getActualQ()
t_before = r.getTimestamp()
c.speedJ([0.0, 0.0, 0.0, 0.0, 0.0, 0.2], 1.0, 0.002)
time.sleep(1.0)
out["speedj_speed"] = r.getActualQd()[5]
out["speedj_secs"] = r.getTimestamp() - t_before
c.speedStop(2.0)
time.sleep(0.2)
out["speedj_moved"] = r.getActualQ()[5] - q_before[5]
out["speed_after_speed_stop"] = max(abs(v) for v in r.getActualQd())

# speedL: 2 cm/s straight up for 0.5 s, then speedStop: the TCP rises about 1 cm along z.
p_before = r.getActualTCPPose()
t_before = r.getTimestamp()
c.speedL([0.0, 0.0, 0.02, 0.0, 0.0, 0.0], 0.5, 0.002)
time.sleep(0.5)
out["speedl_tcp_speed_z"] = r.getActualTCPSpeed()[2]
out["speedl_secs"] = r.getTimestamp() - t_before
c.speedStop(2.0)
time.sleep(0.2)
p_after = r.getActualTCPPose()
out["speedl_rise_m"] = p_after[2] - p_before[2]
out["speedl_drift_m"] = math.dist(p_after[:2], p_before[:2])

# An asynchronous moveJ, stopped by stopJ half-way: the arm decelerates and stays short of
# the target.
q_from = r.getActualQ()
q_far = list(q_from)
q_far[0] -= 0.6
c.moveJ(q_far, 0.5, 1.0, True)
time.sleep(0.6)
c.stopJ(2.0)
time.sleep(0.3)
out["speed_after_stopj"] = max(abs(v) for v in r.getActualQd())
q_stopped = r.getActualQ()
out["stopj_fraction_of_move"] = (q_from[0] - q_stopped[0]) / 0.6

out["program_running"] = c.isProgramRunning()
# ur_rtde reads getJointTorques' registers without waiting for the program to write them
# (it treats the command as a real-time one): the first call returns what the registers
# held before, a second one what get_joint_torques() wrote.
out["joint_torques_first"] = c.getJointTorques()
time.sleep(0.05)
out["joint_torques"] = c.getJointTorques()

# Force mode on and off (a kinematic arm meets no force: it holds still).
q_force = r.getActualQ()
out["force_mode_ok"] = c.forceMode(
    [0, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 0], 2, [2, 2, 1.5, 1, 1, 1]
)
time.sleep(0.3)
out["force_mode_stop_ok"] = c.forceModeStop()
out["force_mode_drift"] = joint_error(q_force)

# setTcp and setPayload: read back over RTDE.
out["set_tcp_ok"] = c.setTcp([0, 0, 0.1, 0, 0, 0])
out["set_payload_ok"] = c.setPayload(1.5, [0, 0, 0.05])
time.sleep(0.05)
out["payload"] = r.getPayload()
out["payload_cog"] = r.getPayloadCog()
# The TCP pose now includes the 0.1 m offset: FK of the joints with it.
out["tcp_offset"] = c.getTCPOffset()

# Disconnect, and construct again.
c.disconnect()
time.sleep(0.2)
c2 = rtde_control.RTDEControlInterface(host)
out["second_construct_running"] = c2.isProgramRunning()
q2 = list(r.getActualQ())
q2[1] += 0.1
out["second_movej_ok"] = c2.moveJ(q2, 1.0, 1.0)
out["second_movej_joint_error"] = joint_error(q2)
c2.disconnect()
r.disconnect()
d.disconnect()
print(json.dumps(out))
