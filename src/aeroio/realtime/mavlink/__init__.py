"""MAVLink in and out: aeroio on a companion computer beside a PX4 or ArduPilot autopilot.

* :mod:`.dialect`: the messages (pymavlink's ArduPilot dialect plus PX4's ESC_STATUS);
* :mod:`.decode`: an autopilot's messages → IMU and rotor events on its clock;
* :mod:`.encode`: aeroio's state → ODOMETRY (and a log → an autopilot's messages);
* :mod:`.link`: the link (UDP, TCP, serial), the live loop and a log streamed as an autopilot;
* :mod:`.options`: the choices, importable without pymavlink.
"""
