"""Drives `convey-robot ursim` with the independent PyPI client ur-rtde (SDU).

RTDEReceiveInterface must read the joints, RTDEControlInterface must connect
(uploading its own control script) and speedJ must move the simulated joints;
RTDEIOInterface must set tool digital output 0 (a gripper's) and
RTDEReceiveInterface must read it back (actual_digital_output_bits, bit 16).
Prints one JSON line with what it saw; exits non-zero on any failure.
"""
import json
import sys
import time

import rtde_control
import rtde_io
import rtde_receive

host = sys.argv[1]
receive = rtde_receive.RTDEReceiveInterface(host)
q0 = receive.getActualQ()
assert len(q0) == 6, q0
control = rtde_control.RTDEControlInterface(host)
assert control.isConnected()
speed = [0.2, 0.0, 0.0, 0.0, 0.0, -0.1]
for _ in range(100):
    control.speedJ(speed, 1.0, 0.01)
    time.sleep(0.01)
moving = receive.getActualQd()
control.speedStop()
time.sleep(0.4)
q1 = receive.getActualQ()
control.stopScript()
control.disconnect()
io = rtde_io.RTDEIOInterface(host)
tool_out = []
for level in (True, False):
    io.setToolDigitalOut(0, level)
    time.sleep(0.1)
    tool_out.append(receive.getDigitalOutState(16))
io.disconnect()
receive.disconnect()
moved = [b - a for a, b in zip(q0, q1)]
print(json.dumps({"q0": q0, "q1": q1, "moved": moved, "qd_while_moving": moving, "tool_out_0": tool_out}))
assert abs(moving[0] - 0.2) < 1e-6 and abs(moving[5] + 0.1) < 1e-6, moving
assert 0.15 < moved[0] < 0.3 and -0.15 < moved[5] < -0.07, moved
assert all(abs(m) < 1e-9 for m in moved[1:5]), moved
assert tool_out == [True, False], tool_out
