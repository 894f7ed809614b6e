"""Blackbird (Antonini et al., 2018) as processed by IMO: ``data.hdf5`` +
``stamped_groundtruth_imu.txt`` in one folder.

Publisher conventions → aeroio:

* the IMU frame is forward-right-down (it reads ≈ −9.8 m/s² on z at hover). Body FLU is the IMU
  frame turned 180° about x: ``R_body_imu = diag(1, −1, −1)``, applied to acc and gyro;
* ground truth is the pose of the *IMU* frame in a z-up world, quaternion x,y,z,w; the body
  attitude is ``R_wb = R_wi · R_body_imuᵀ``; velocity is world-frame;
* ``thrust`` is (0, 0, −(C_T/m)·Σωᵢ²) with ωᵢ in RPM, C_T = 2.03e-8, m = 0.915 kg. Only the
  collective is recoverable: the log carries the equal per-motor speed sqrt(Σωᵢ²/4) (rad/s) and
  ``Rotors.collective = True``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.geometry import RPM_TO_RAD_S
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import build_log, column_block, require, unit_quaternions
from aeroio.readers.hdf5 import open_hdf5

C_T = 2.03e-8
"""Thrust coefficient used by IMO's processing, N/RPM²."""
MASS = 0.915
"""Blackbird vehicle mass, kg."""
R_BODY_IMU = np.diag([1.0, -1.0, -1.0])
"""IMU (forward-right-down) → body (forward-left-up)."""
PLATFORM = Platform(name="Blackbird", mass=MASS, n_motors=4)
GT_FILE = "stamped_groundtruth_imu.txt"


def collective_speed(thrust_z: np.ndarray) -> np.ndarray:
    """Equal per-motor rotor speed (rad/s) from IMO's ``thrust`` z component (m/s², negative)."""
    sum_sq_rpm = np.maximum(-thrust_z, 0.0) * MASS / C_T
    return np.sqrt(sum_sq_rpm / 4.0) * RPM_TO_RAD_S


def read_groundtruth_txt(path: Path) -> np.ndarray:
    """(K, 11) rows ``ts x y z qx qy qz qw vx vy vz`` of IMO's ground-truth text file."""
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    try:
        g = np.loadtxt(path, comments="#", ndmin=2)
    except ValueError as e:
        raise LogError(f"malformed ground-truth text: {e}", file=file, stream="gt") from None
    require(g.shape[1] == 11 and g.shape[0] >= 2,
            f"expected ≥2 rows of 11 columns (ts x y z qx qy qz qw vx vy vz), got {g.shape}",
            file=file, stream="gt")
    return g


def read_blackbird(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read an IMO-processed Blackbird folder (or its ``data.hdf5``)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    h5 = folder / "data.hdf5"
    file = str(h5)
    with open_hdf5(h5, ("ts", "accel_calib", "gyro_calib", "thrust")) as d:
        t = d["ts"]
        n = t.shape[0]
        acc = column_block(d["accel_calib"], 3, file=file, stream="accel_calib", n=n)
        gyr = column_block(d["gyro_calib"], 3, file=file, stream="gyro_calib", n=n)
        thrust = column_block(d["thrust"], 3, file=file, stream="thrust", n=n)
    g = read_groundtruth_txt(folder / GT_FILE)
    q_imu = unit_quaternions(g[:, 4:8], file=str(folder / GT_FILE), stream="gt.q")
    q_body = (Rotation.from_quat(q_imu) * Rotation.from_matrix(R_BODY_IMU.T)).as_quat()
    conversions = [
        "IMU forward-right-down → body FLU: acc and gyro multiplied by diag(1, -1, -1)",
        "GT attitude of the IMU frame → body: R_wb = R_wi · diag(1, -1, -1)",
        f"collective rotor speed from thrust: sqrt(-thrust_z·m/C_T/4) RPM (m={MASS}, C_T={C_T})"
        " → rad/s",
    ]
    return build_log(
        file=file, name=folder.name if folder.name not in ("train", "val", "test")
        else f"{folder.parent.name}-{folder.name}", source="blackbird",
        imu=(t, acc @ R_BODY_IMU.T, gyr @ R_BODY_IMU.T),
        rotors=(t, np.repeat(collective_speed(thrust[:, 2])[:, None], 4, axis=1)),
        collective=True, gt=(g[:, 0], g[:, 1:4], q_body, g[:, 8:11]), platform=PLATFORM,
        conversions=conversions, policy=policy, R_body_imu=R_BODY_IMU,
    )
