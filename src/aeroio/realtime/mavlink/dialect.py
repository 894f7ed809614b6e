"""The MAVLink messages aeroio speaks: pymavlink's ArduPilot dialect (MAVLink 2; it holds the
common set and ArduPilot's ``ESC_TELEMETRY_*``) plus PX4's ``ESC_STATUS`` (id 291), which
pymavlink's dialects do not carry (it lives in PX4's own message set).

``ESC_STATUS`` is written here in the form pymavlink's generator gives every message, from its
definition in MAVLink's XML::

    <message id="291" name="ESC_STATUS">
      <field type="uint8_t" name="index">Index of the first ESC in this message.</field>
      <field type="uint64_t" name="time_usec" units="us">Timestamp.</field>
      <field type="int32_t[4]" name="rpm" units="rpm">Reported motor RPM from each ESC.</field>
      <field type="float[4]" name="voltage" units="V">Voltage measured from each ESC.</field>
      <field type="float[4]" name="current" units="A">Current measured from each ESC.</field>
    </message>

Its CRC extra (10) is what MAVLink's C headers define; a test recomputes it from the
definition with pymavlink's own checksum.
"""

# ruff: noqa: RUF012  (the class attributes are pymavlink's message layout, read by its codec)
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["ESC_STATUS_FIELDS", "MAVLink_esc_status_message", "mavlink", "pack"]

ESC_STATUS_ID = 291
ESC_STATUS_FIELDS = (("index", "uint8_t", 0), ("time_usec", "uint64_t", 0),
                     ("rpm", "int32_t", 4), ("voltage", "float", 4), ("current", "float", 4))
"""(name, type, array length) in the XML's order (the wire order sorts them by type size)."""


class MAVLink_esc_status_message(mavlink.MAVLink_message):
    """PX4's ESC telemetry: RPM (negative in reverse) of ESCs ``index`` .. ``index`` + 3 at
    ``time_usec`` (the autopilot's clock, as its IMU messages)."""

    id = ESC_STATUS_ID
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = None
    instance_offset = -1

    def __init__(self, index: int, time_usec: int, rpm, voltage, current) -> None:
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.index, self.time_usec = index, time_usec
        self.rpm, self.voltage, self.current = rpm, voltage, current

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.time_usec, *self.rpm, *self.voltage, *self.current, self.index),
            force_mavlink1=force_mavlink1)


# the decoder looks messages up by id in the dialect's map (291 is free there)
mavlink.mavlink_map.setdefault(ESC_STATUS_ID, MAVLink_esc_status_message)


def pack(msg, mav) -> bytes:
    """The bytes of ``msg`` sent by ``mav`` (its system, component and sequence number, which
    then advances, as pymavlink's own ``send`` does)."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf
