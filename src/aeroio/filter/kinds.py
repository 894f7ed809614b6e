"""What a filter measurement observes: its kind, dimension and gate-recovery block, and the
error-state layout they index (the order of :mod:`aeroio.filter.kernel`). Pure constants, light to
import."""

from __future__ import annotations

from enum import IntEnum

import numpy as np

NX = 16
"""Error-state dimension: δθ, δv, δp, δb_a, δb_g (3 each) and δb_h (the barometer's bias)."""
NR = 22
"""Length of a state record: R row-major (9), v, p, b_a, b_g (3 each), b_h."""
ERROR_STATE = tuple(f"{b}_{a}" for b in ("th", "v", "p", "ba", "bg") for a in "xyz") + ("bh",)
"""Names of the error-state components, in order (the columns of the covariance files)."""


class Kind(IntEnum):
    """What a measurement observes (the ``kind`` column of the update records). Each kind is one
    small model (``observe`` in its sensor's module, :mod:`aeroio.filter.sensors`), and all share
    the Joseph-form step of :func:`aeroio.filter.kernel.update`."""

    BODY_VELOCITY = 0
    """The network's body velocity z (3,) m/s: h = Rᵀ v (paper eqs. 7-8)."""
    GPS_VELOCITY = 1
    """GPS velocity z (3,) m/s world: h = v."""
    GPS_POSITION = 2
    """GPS position z (3,) m world (about the filter's start): h = p."""
    HEIGHT = 3
    """Barometric height z (1,) m (about the filter's start): h = p_z + b_h."""
    HEADING = 4
    """Magnetometer heading: z (3,) the calibrated body field (unit), aux (3,) the world field
    (unit): the angle about world z between the tilt-compensated field and the world field."""
    MAGNETOMETER = 5
    """Magnetometer, 3-axis: z (3,) the calibrated body field (unit), aux (3,) the world field:
    h = Rᵀ m_w."""
    ZERO_VELOCITY = 6
    """Standstill: z (3,) = 0 m/s world: h = v."""
    ZERO_RATE = 7
    """Standstill: z (3,) rad/s the mean gyroscope rate over the still interval: h = b_g."""


N_KINDS = len(Kind)
DIM = np.array([3, 3, 3, 1, 1, 3, 3, 3])
"""Measurement dimension of each kind (rows of z used)."""
RECOVER_BLOCK = np.array([3, 3, 6, 8, 2, -1, 3, -1])
"""First error-state index that gate recovery inflates for each kind (−1: never recovered, a
disturbed magnetometer or a vehicle that only seemed still is gated, not forced): the velocity,
the position, the height, the heading."""
LABEL = {Kind.BODY_VELOCITY: "network", Kind.GPS_VELOCITY: "gps-velocity",
         Kind.GPS_POSITION: "gps-position", Kind.HEIGHT: "baro", Kind.HEADING: "mag-heading",
         Kind.MAGNETOMETER: "mag-field", Kind.ZERO_VELOCITY: "zero-velocity",
         Kind.ZERO_RATE: "zero-rate"}
"""Each kind's name in results and messages."""
