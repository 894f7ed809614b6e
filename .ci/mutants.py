"""Mutation check: plant known-dangerous bugs in the filter, metrics and readers one at a time and
require the tests that guard each to fail. Prints the score; exits non-zero if a mutant
survives. Run from the repository root: ``python .ci/mutants.py`` (about 3 minutes)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "aeroio"

# (name, file, original text, mutant text, tests that must catch it)
MUTANTS = [
    ("RTE/RVE interval 5 s → 1 s", "eval/metrics.py",
     "delta: float = 5.0, align", "delta: float = 1.0, align", "tests/eval/test_metrics.py"),
    ("metrics drop the z axis", "eval/metrics.py",
     "np.sqrt(np.mean(np.sum(err**2, axis=1)))", "np.sqrt(np.mean(np.sum(err[:, :2]**2, axis=1)))",
     "tests/eval/test_metrics.py"),
    ("gravity sign in preintegration", "filter/strapdown.py",
     "vs[j] = v + GRAVITY * T", "vs[j] = v - GRAVITY * T", "tests/filter/test_ekf.py"),
    ("velocity–position process-noise cross term removed", "filter/kernel.py",
     "Pn[3 + i, 6 + i] += qa * 0.5 * dt**3\n        Pn[6 + i, 3 + i] += qa * 0.5 * dt**3",
     "Pn[3 + i, 6 + i] += 0.0\n        Pn[6 + i, 3 + i] += 0.0",
     "tests/filter/test_kernel.py"),
    ("sign of the measurement Jacobian's attitude block", "filter/sensors/network.py",
     "H[:, 0:3] = mm3(RT, skew(v))", "H[:, 0:3] = -mm3(RT, skew(v))",
     "tests/filter/test_kernel.py"),
    ("sign of the velocity–attitude transition block", "filter/kernel.py",
     "F_tbg, F_vt, F_vba = -RJ * dt, -S * dt, -R * dt",
     "F_tbg, F_vt, F_vba = -RJ * dt, S * dt, -R * dt", "tests/filter/test_kernel.py"),
    ("χ² gate that never fires", "filter/kernel.py",
     "if gate > 0 and nis > gate:", "if gate > 0 and nis > 1e12 * gate:",
     "tests/filter/test_kernel.py tests/filter/test_ekf.py"),
    ("update one IMU sample late", "filter/kernel.py",
     "while j < m and t_meas[j] <= t + tol:", "while j < m and t_meas[j] <= t - 1e-3:",
     "tests/filter/test_ekf.py"),
    ("DIDO quaternion left in w,x,y,z order", "readers/dido.py",
     "wxyz_to_xyzw(q_wxyz)", "np.asarray(q_wxyz)", "tests/readers/test_bad_input.py"),
    ("Blackbird IMU frame not turned to FLU", "readers/blackbird.py",
     "R_BODY_IMU = np.diag([1.0, -1.0, -1.0])", "R_BODY_IMU = np.diag([1.0, 1.0, 1.0])",
     "tests/readers"),
    ("streaming update at the newest sample forgets its gate count", "realtime/rollback.py",
     "self._rejected, self._X[j], self._P[j])", "self._rejected.copy(), self._X[j], self._P[j])",
     "tests/realtime/test_rollback.py"),
    ("streaming replay applies the measurement 5 ms late", "realtime/rollback.py",
     "o[0][0], o[1][0], o[2][0], o[3][0], o[4][0] = tau, int(kind)",
     "o[0][0], o[1][0], o[2][0], o[3][0], o[4][0] = tau + 0.005, int(kind)",
     "tests/realtime/test_rollback.py"),
    ("linear interpolation off by one sample", "geometry.py",
     "y = (x1 - x0) / (t1 - t0) * (tq - t0) + x0", "y = (x1 - x0) / (t1 - t0) * (tq - t1) + x0",
     "tests/test_geometry.py"),
    ("rotor normalisation re-centred per window", "models/aiio.py",
     "return (w2 - self.mean) / self.std", "return (w2 - w2.mean(dim=1, keepdim=True)) / self.std",
     "tests/models/test_models.py"),
    ("attitude error as the mean angle, not the RMS", "eval/metrics.py",
     "att = float(np.degrees(np.sqrt(np.mean(ang**2))))", "att = float(np.degrees(np.mean(ang)))",
     "tests/eval/test_metrics.py"),
    ("streaming skips the σ calibration", "realtime/odometry.py",
     "Sigma = self.cfg.measurement_cov(np.diag(sigma[0] ** 2))", "Sigma = np.diag(sigma[0] ** 2)",
     "tests/realtime/test_odometry.py"),
    ("offline filter skips the σ calibration", "filter/ekf.py",
     "S[net] = cfg.measurement_cov(S[net])", "S[net] = S[net]",
     "tests/realtime/test_odometry.py"),
    ("a speed model takes motor commands silently", "models/inference.py",
     "if self.cfg.uses_rotors and seq.command != self.trained_command:",
     "if False:", "tests/train/test_training.py"),
    ("gate recovery never re-anchors", "filter/kernel.py",
     "if b < 0 or recover_after <= 0 or n_rejected + 1 < recover_after:", "if True:",
     "tests/filter/test_robust.py"),
    ("MAVLink IMU left in FRD", "realtime/mavlink/decode.py",
     "acc = FRD_TO_FLU @ (np.array", "acc = (np.array", "tests/realtime/test_mavlink.py"),
    ("ODOMETRY velocity in the world frame, not the body's", "realtime/mavlink/encode.py",
     "vb = FLU_TO_FRD @ R.T @ state.v", "vb = FLU_TO_FRD @ state.v",
     "tests/realtime/test_mavlink.py"),
    ("ODOMETRY stamped with an IMU sample not yet filtered", "realtime/mavlink/link.py",
     "        t = usec * US_TO_S", "        usec = dec.imu_usec or 0\n        t = usec * US_TO_S",
     "tests/realtime/test_mavlink.py"),
    ("ESC_TELEMETRY never paired with the IMU sample after it", "realtime/mavlink/decode.py",
     "if after < 0.25 * before:", "if False:", "tests/realtime/test_mavlink.py"),
    ("GPS fix applied after its instant, not before", "filter/sensors/gps.py",
     "tau = t - self.cfg.gps_delay", "tau = t + self.cfg.gps_delay",
     "tests/filter/test_sensors.py"),
    ("the barometer's bias left out of its model", "filter/sensors/baro.py",
     "H[0, 15] = 1.0", "H[0, 15] = 0.0", "tests/filter/test_kernel.py"),
    ("sign of the magnetometer heading's tilt coupling", "filter/sensors/mag.py",
     "H[0, 0] = -u[2] * u[0] / h2", "H[0, 0] = u[2] * u[0] / h2",
     "tests/filter/test_kernel.py"),
    ("the world field rotated the wrong way at the start", "filter/sensors/mag.py",
     "m_w = Rotation.from_quat(q).apply(", "m_w = Rotation.from_quat(q).inv().apply(",
     "tests/filter/test_sensors.py"),
    ("a late measurement erases the updates after it", "realtime/rollback.py",
     "if not self._applied or self._applied[-1][0] <= t_j:", "if True:",
     "tests/realtime/test_odometry.py"),
    ("reference alignment applied the wrong way round", "log/align.py",
     "q = (Rotation.from_quat(log.gt.q) * Rotation.from_rotvec(found.rotvec)).as_quat()",
     "q = (Rotation.from_quat(log.gt.q) * Rotation.from_rotvec(-found.rotvec)).as_quat()",
     "tests/log/test_align.py"),
    ("interval means taken at the piece's start, not its middle", "geometry.py",
     "acc += (w - u) * (x[j] + d * (0.5 * (u + w) - t[j]))",
     "acc += (w - u) * (x[j] + d * (u - t[j]))", "tests/test_geometry.py"),
    ("streaming grid samples the IMU of a mean-IMU network", "realtime/grid.py",
     "self.mean = ImuResampling(imu) == ImuResampling.mean", "self.mean = False",
     "tests/realtime/test_rollback.py"),
    ("levelled start loses the reference's heading", "filter/init.py",
     "turn = float(heading(init.q[None])[0] - heading(tilt[None])[0])", "turn = 0.0",
     "tests/filter/test_init.py"),
    ("mirror augmentation negates the rate about y, not x", "train/loop.py",
     'b["gyr"][flip, :, 0] *= -1', 'b["gyr"][flip, :, 1] *= -1',
     "tests/train/test_training.py"),
    ("re-applied measurements keep the gate counters of their first application",
     "realtime/rollback.py",
     "self._applied = [m for m in self._applied if m[0] <= t_j] + _met(batch, upd, start)",
     "self._applied = [m for m in self._applied if m[0] <= t_j] + batch",
     "tests/realtime/test_rollback.py"),
    ("a source's share given to each of its windows, not spread over them", "train/loop.py",
     "else x / max(c, 1.0)", "else x", "tests/train/test_sources.py"),
    ("rotor order read with the pitch moment's sign reversed", "sim/identify_sensors.py",
     "np.stack([ROTOR_Y, -ROTOR_X, ROTOR_SPIN])", "np.stack([ROTOR_Y, ROTOR_X, ROTOR_SPIN])",
     "tests/sim/test_identify_sensors.py"),
    ("blackbox acc_lpf_hz read as Hz, not hundredths of Hz", "readers/betaflight.py",
     'hz = float(raw.split(",")[0]) * ACC_LPF_UNIT', 'hz = float(raw.split(",")[0])',
     "tests/readers/test_betaflight.py"),
    ("a race data set's vertical amplitude left at 0.5 m", "sim/dataset.py",
     "height = cfg.vertical * size", "height = TrajectoryConfig.height",
     "tests/sim/test_simulate.py"),
    ("a magnetometer calibration file read back without its motor term", "filter/sensors/mag.py",
     '("offset_uT", "A_per_uT", "motor_uT")', '("offset_uT", "A_per_uT", "offset_uT")',
     "tests/filter/test_sensors.py"),
    ("offline resampling takes rotor telemetry as stamped despite the model's delay",
     "log/resample.py", "log = advance_rotors(log, rotor_delay)", "log = advance_rotors(log, 0.0)",
     "tests/log/test_resample.py tests/train/test_sources.py"),
    ("the streaming grid does not wait the rotor delay longer", "realtime/grid.py",
     "self._wait = policy.hold + self.rotor_delay", "self._wait = policy.hold",
     "tests/realtime/test_odometry.py"),
    ("IMU bias residuals taken at the interval's start attitude, not its middle",
     "filter/calibration.py",
     "R_mid = R[:-1] * Rotation.from_rotvec(0.5 * (R[:-1].inv() * R[1:]).as_rotvec())",
     "R_mid = R[:-1]", "tests/filter/test_calibration.py"),
    ("an offline window kept although its last target has no reference", "data/windows.py",
     "ok[j - cfg.length + 1:j + 1].all()", "ok[j - cfg.length + 1:j].all()",
     "tests/data/test_windows.py"),
    ("the barometer bias's random walk left out of the process noise", "filter/kernel.py",
     "    Pn[15, 15] += noise[4] ** 2 * dt", "    Pn[15, 15] += 0.0 * dt",
     "tests/filter/test_kernel.py"),
    ("the detached phase's Huber loss at the default δ whatever the recipe says", "train/loop.py",
     "return huber(pred, tgt, cfg.huber_delta) + gaussian_nll(",
     "return huber(pred, tgt, 0.1) + gaussian_nll(", "tests/train/test_training.py"),
    ("a dense network's prediction taken at the window's first token, not its last",
     "models/inference.py", "m, s = m[:, -1], s[:, -1]\n        return m.cpu()",
     "m, s = m[:, 0], s[:, 0]\n        return m.cpu()", "tests/models/test_inference.py"),
    ("an accelerometer-bias augmentation drawn per sample, not per window", "train/loop.py",
     'b["acc"] += rng.normal(0, cfg.augment_acc_bias, (n, 1, 3))',
     'b["acc"] += rng.normal(0, cfg.augment_acc_bias, b["acc"].shape)',
     "tests/train/test_training.py"),
    ("the binary blackbox's eRPM divided by the motor's poles, not its pole pairs",
     "readers/betaflight.py", "erpm_to_rad_s(np.abs(erpm) * 100.0, poles)",
     "erpm_to_rad_s(np.abs(erpm) * 100.0, poles / 2.0)", "tests/readers/test_blackbox.py"),
    ("the Joseph form's correction dropped (exact only for the optimal gain, not with consider "
     "states)", "filter/kernel.py",
     "Pn[i, j] = L[i, j] + C[i, 0] * K[j, 0] + C[i, 1] * K[j, 1] + C[i, 2] * K[j, 2]",
     "Pn[i, j] = L[i, j]", "tests/filter/test_kernel.py"),
    ("a final fit keeps its best epoch on the training windows, not its last", "train/loop.py",
     "improved = rmse < self.best or cfg.final_fit", "improved = rmse < self.best",
     "tests/train/test_training.py::test_a_final_fit_keeps_the_last_epoch_whatever_validation_"
     "says"),
    ("a final fit leaves the sources split val out of training", "train/config.py",
     'return dataclasses.replace(src, split="train")', "return src",
     "tests/train/test_training.py::test_a_final_fit_trains_on_val_and_leaves_test_apart"),
    ("adapt ships the held-back model although it made a final fit", "eval/adapt.py",
     'shutil.copyfile(out / f"{cfg.name}-final" / "last.pt", ckpt)',
     "shutil.copyfile(chosen, ckpt)",
     "tests/eval/test_adapt.py::test_a_final_fit_trains_on_the_held_back_part_too_for_the_"
     "epochs_chosen_on_it"),
    ("ArduPilot's raw gyroscope averaged over the interval before each sample, not centred",
     "readers/ardupilot.py", "interval_means(t + 0.5 * h, h, tf, fast[:, 1:4])",
     "interval_means(t, h, tf, fast[:, 1:4])",
     "tests/readers/test_ardupilot.py::test_a_slow_imu_message_gives_way_to_the_raw_samples"),
    ("bf16 inference runs the per-modality convolutions in bf16", "models/base.py",
     "with torch.autocast(device, enabled=False):\n                h = self.embed(",
     "with torch.autocast(device, enabled=True):\n                h = self.embed(",
     "tests/models/test_precision.py"),
    ("the compact ONNX graph's last layer queries the first token", "models/onnx_graph.py",
     'x = g.one("Slice", x, g.const([-1], np.int64)',
     'x = g.one("Slice", x, g.const([0], np.int64)', "tests/models/test_onnx_graph.py"),
    ("the compact ONNX graph's ensemble drops the members' disagreement",
     "models/onnx_graph.py", 'average(g.one("Mul", dev, dev))',
     'g.one("Mul", average(dev), average(dev))', "tests/models/test_onnx_graph.py"),
    ("the magnetometer's interval means taken over unnormalised samples",
     "filter/sensors/mag.py", "out += self._bins.add(tk, u[k])",
     "out += self._bins.add(tk, m[k])", "tests/filter/test_sensors.py"),
    ("a slerp among many keyframes keeps only the left end of each interval", "geometry.py",
     "keep = np.unique(np.concatenate([k, k + 1]))", "keep = np.unique(k)",
     "tests/test_geometry.py"),
    ("the TUM trajectory written comma-separated", "tables.py",
     '"# t x y z qx qy qz qw", " ")', '"# t x y z qx qy qz qw", ",")', "tests/test_tables.py"),
]


def main() -> int:
    killed = 0
    for name, rel, old, new, tests in MUTANTS:
        path = SRC / rel
        text = path.read_text()
        if text.count(old) != 1:
            print(f"mutant '{name}': the original text is not found once in {rel}")
            return 2
        try:
            path.write_text(text.replace(old, new))
            cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                   *tests.split()]
            r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        finally:
            path.write_text(text)
        caught = r.returncode != 0
        killed += caught
        print(f"{'killed  ' if caught else 'SURVIVED'} {name} ({rel})")
    n = len(MUTANTS)
    print(f"mutation score: {killed}/{n} killed")
    return 0 if killed == n else 1


if __name__ == "__main__":
    sys.exit(main())
