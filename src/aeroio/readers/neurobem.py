"""NeuroBEM (Bauersfeld et al., RSS 2021): the publisher's processed CSV and the N×41 ``.mat``
conversion found in later papers' repositories.

Columns (.mat; the CSV has the same quantities under named headers): 0 t | 1-3 angular
acceleration | 4-6 angular velocity body rad/s | 7-10 quaternion x,y,z,w body→world | 11-13 specific
force body m/s² | 14-16 velocity **body** m/s | 17-19 position world m | 20-23 motor speeds rad/s |
24-27 motor accelerations | 28 battery | 29-40 model and residual forces/torques.
Velocity is rotated into the world frame (v_w = R·v_b). IMU columns were filtered by the publisher.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from aeroio.errors import LogError
from aeroio.log.clean import GapPolicy
from aeroio.log.types import FlightLog, Platform
from aeroio.readers.base import build_log, read_csv_frame, require, unit_quaternions

PLATFORM = Platform(name="NeuroBEM racer", mass=0.772, n_motors=4)
CSV_COLUMNS = (
    ["t"] + [f"ang vel {a}" for a in "xyz"] + [f"quat {a}" for a in "xyzw"]
    + [f"acc {a}" for a in "xyz"] + [f"vel {a}" for a in "xyz"] + [f"pos {a}" for a in "xyz"]
    + [f"mot {i}" for i in range(1, 5)]
)
_MAT_INDEX = [0, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23]


def _from_table(x: np.ndarray, file: str, name: str, policy: GapPolicy | None,
                repairs: tuple[str, ...] | list[str] = ()) -> FlightLog:
    """``x`` (N, 21) in CSV_COLUMNS order → FlightLog."""
    t, gyr, q, acc, v_body, p, mot = (x[:, 0], x[:, 1:4], x[:, 4:8], x[:, 8:11], x[:, 11:14],
                                     x[:, 14:17], x[:, 17:21])
    q = unit_quaternions(q, file=file, stream="gt.q")
    v_world = Rotation.from_quat(q).apply(v_body)
    return build_log(
        file=file, name=name, source="neurobem", imu=(t, acc, gyr), rotors=(t, mot),
        gt=(t, p, q, v_world), platform=PLATFORM, policy=policy,
        conversions=["velocity body → world: v_w = R·v_b"], repairs=repairs,
    )


def read_neurobem_mat(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read a ``bemnn*.mat`` file (MATLAB v5, one N×41 float64 array named like the file)."""
    import scipy.io

    path = Path(path)
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    try:
        mat = scipy.io.loadmat(path)
    except Exception as e:  # scipy raises several types for corrupt files
        raise LogError(f"not a readable MATLAB file (truncated?): {e}", file=file) from None
    arrays = [v for k, v in mat.items() if not k.startswith("__") and isinstance(v, np.ndarray)]
    require(len(arrays) == 1, f"expected one data array, found {len(arrays)}", file=file)
    x = arrays[0]
    require(x.ndim == 2 and x.shape[1] == 41, f"wrong shape {x.shape}, expected (N, 41)",
            file=file, stream=path.stem)
    return _from_table(x[:, _MAT_INDEX].astype(np.float64), file, path.stem, policy)


def read_neurobem_csv(path: str | Path, policy: GapPolicy | None = None) -> FlightLog:
    """Read the publisher's processed CSV (headers ``t, ang vel x, ..., mot 4``)."""

    path = Path(path)
    file = str(path)
    df = read_csv_frame(path)
    missing = [c for c in CSV_COLUMNS if c not in df.columns]
    require(not missing, f"missing column {missing[0]!r}" if missing else "", file=file)
    try:
        x = df[CSV_COLUMNS].to_numpy(dtype=np.float64)
    except ValueError as e:
        raise LogError(f"non-numeric value: {e}", file=file) from None
    return _from_table(x, file, path.stem, policy, df.attrs["repairs"])
