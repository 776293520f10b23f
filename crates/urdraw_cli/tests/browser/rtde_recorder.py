"""Records a sim-server's state through ur-rtde's receive interface, as a UR user would read
it: one JSON line every 10 ms (wall time in ms, actual q and qd, safety and robot mode) until
killed. usage: python rtde_recorder.py HOST"""

import json
import sys
import time

import rtde_receive

receive = rtde_receive.RTDEReceiveInterface(sys.argv[1], 500.0)
print(json.dumps({"ready": True}), flush=True)
while True:
    print(
        json.dumps(
            {
                "t": time.time() * 1000.0,
                "q": receive.getActualQ(),
                "qd": receive.getActualQd(),
                "safety": receive.getSafetyMode(),
                "robot": receive.getRobotMode(),
            }
        ),
        flush=True,
    )
    time.sleep(0.01)
