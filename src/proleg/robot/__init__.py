"""A robot at the other end of a serial line, above ``proleg.formats`` (no simulator).

- ``interface``: the ``Robot`` protocol every robot, real or simulated, implements, its
  clocks and faults;
- ``wire_protocol``: the PL1 frames (docs/hardware.md);
- ``serial_robot``: the host's side of the line (pyserial, imported when used);
- ``wire_server``: the robot's side, what firmware does (served by ``proleg robot-sim``);
- ``drive_loop``: the deterministic controller of a policy file run in real time, its log
  and its timing (``proleg drive`` parses its arguments and prints around it).
"""
