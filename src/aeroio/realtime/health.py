"""Health of the streaming odometry: flags of the current state and running counts."""

from __future__ import annotations

from dataclasses import dataclass, field

from aeroio.filter.kernel import UpdateStatus


@dataclass(frozen=True)
class Health:
    """Flags of the current state."""

    initialised: bool
    rotor_held: bool
    """The last network window used held (not measured) rotor values."""
    network_skipped: bool
    """The last scheduled network update was skipped (stale rotor data)."""
    last_update_rejected: bool
    """The χ² gate rejected the last network measurement."""
    late_dropped: int
    """Rotor packets dropped because they arrived after their time was closed."""
    updates: int
    rejected: int
    skipped: int
    recovered: int = 0
    """Gate recoveries: the filter re-anchored its velocity after consecutive rejections."""
    imu_gaps: int = 0
    """IMU intervals longer than ``Odometry.imu_gap`` (propagated across, covariance grown)."""
    imu_gap_last: bool = False
    """The last IMU sample came after such a gap."""


@dataclass
class HealthMonitor:
    """What :class:`Health` reports, kept up to date by the odometry."""

    rotor_held: bool = False
    network_skipped: bool = False
    rejected_last: bool = False
    imu_gap: bool = False
    late: int = 0
    updates: int = 0
    rejected: int = 0
    skipped: int = 0
    recovered: int = 0
    imu_gaps: int = 0
    _key: tuple = field(default=(), init=False, repr=False, compare=False)
    _report: Health | None = field(default=None, init=False, repr=False, compare=False)
    """The last report and the flags it was built from."""

    def imu(self, gap: bool) -> None:
        self.imu_gap = gap
        self.imu_gaps += int(gap)

    def skip(self) -> None:
        self.network_skipped = True
        self.skipped += 1

    def update(self, status: UpdateStatus, held: bool) -> None:
        """A network update that ended as ``status``."""
        ok = status >= UpdateStatus.ACCEPTED
        self.network_skipped = False
        self.rotor_held = held
        self.updates += int(ok)
        self.rejected += int(not ok)
        self.recovered += int(status == UpdateStatus.RECOVERED)
        self.rejected_last = not ok

    def report(self, initialised: bool) -> Health:
        """The flags now (the same object as long as nothing changed: one per IMU sample)."""
        key = (initialised, self.rotor_held, self.network_skipped, self.rejected_last,
               self.late, self.updates, self.rejected, self.skipped, self.recovered,
               self.imu_gaps, self.imu_gap)
        if key != self._key:
            self._key, self._report = key, Health(*key)
        assert self._report is not None
        return self._report

