"""The streaming odometry's health report follows every flag and count it is built from."""

from dataclasses import fields

from aeroio.filter.kernel import UpdateStatus
from aeroio.realtime.health import Health, HealthMonitor


def test_the_report_changes_with_every_field_and_only_then():
    h = HealthMonitor()
    first = h.report(True)
    assert h.report(True) is first  # nothing changed: the same report
    assert h.report(False).initialised is False and h.report(True).initialised is True
    steps = [
        (lambda: h.imu(True), {"imu_gaps": 1, "imu_gap_last": True}),
        (lambda: h.imu(False), {"imu_gaps": 1, "imu_gap_last": False}),
        (h.skip, {"skipped": 1, "network_skipped": True}),
        (lambda: h.update(UpdateStatus.GATED, True),
         {"rejected": 1, "last_update_rejected": True, "rotor_held": True,
          "network_skipped": False}),
        (lambda: h.update(UpdateStatus.RECOVERED, False),
         {"updates": 1, "recovered": 1, "last_update_rejected": False, "rotor_held": False}),
        (lambda: setattr(h, "late", h.late + 2), {"late_dropped": 2}),
    ]
    before = {f.name: getattr(first, f.name) for f in fields(Health)}
    for step, want in steps:
        step()
        now = h.report(True)
        expect = {**before, **want}
        assert {f.name: getattr(now, f.name) for f in fields(Health)} == expect
        before = expect
