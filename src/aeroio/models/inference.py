"""Running a trained network over a whole sequence (online windows, stride configurable). torch
is imported only where torch runs: a shipped model with its export runs without it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from aeroio.data.sequence import Sequence
from aeroio.data.windows import WindowConfig, WindowSet
from aeroio.errors import AeroioError
from aeroio.models.config import rotor_kind_mismatch
from aeroio.models.precision import Precision, Runtime

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True)
class Predictions:
    """Network outputs at window ends. t (M,) s; mean (M, 3); sigma (M, 3) (same units as the
    target: body velocity m/s, or world displacement m for IMO-style models); target name."""

    t: np.ndarray
    mean: np.ndarray
    sigma: np.ndarray
    target: str
    window_s: float
    """Time spanned by one window (s): displacement / window_s is an average velocity."""


BATCH = (128, 1024)
"""Windows per forward pass on CPU and on CUDA. On CPU the activations of 128 windows (about
2.5 MB at width 48) stay in cache: on a 2-core EPYC, 2381 windows took 1.0 s at 64 or 128 and
1.3–1.5 s at 256 or 512."""


def bf16_supported(device: str = "cpu") -> bool:
    """Whether ``device`` runs bf16 matrix products natively (oneDNN's check on CPU)."""
    import torch

    if torch.device(device).type == "cuda":
        return torch.cuda.is_bf16_supported()
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def trained_collective(ck) -> bool | None:
    """Whether the checkpoint ``ck``'s training flights had only collective rotor data (None:
    unknown)."""
    coll = ck.data.get("rotor_collective")
    if coll is None and "ensemble" not in ck.data and ck.data.get("rotor_stats"):
        # checkpoints from before the flag: per-motor statistics that differ between motors
        # were measured on per-motor data
        m = ck.data["rotor_stats"]["mean"]
        coll = None if len(set(round(x, 3) for x in m)) == 1 else False
    return coll


class Predictor:
    """A network with the window length and rate taken from its checkpoint, never constants.
    ``precision`` bf16 falls back to fp32 where the device lacks bf16 units (``precision``
    then says fp32: what ran). ``runtime`` chooses what runs it (:class:`Runtime`), and the
    attribute ``runtime`` says what does; onnxruntime reads the network's weights once, here (a
    network changed afterwards is not seen). ``session``: an onnxruntime session to run instead
    of ``net`` (which may then be None; :meth:`from_checkpoint` passes a shipped export's)."""

    def __init__(self, net: torch.nn.Module | None, model_cfg, device: str = "cpu",
                 trained_collective: bool | None = None, trained_command: bool = False,
                 precision: Precision = Precision.fp32, runtime: Runtime = Runtime.auto,
                 session=None) -> None:
        from aeroio.models import onnx_graph

        self.cfg = model_cfg
        self.device = device
        """Where the network runs ("cpu", "cuda:0")."""
        self.trained_collective = trained_collective
        """Whether the training flights had only collective rotor data (None: unknown)."""
        self.trained_command = trained_command
        """Whether the rotor input it was trained on is motor commands, not speeds."""
        self.export: Path | None = None
        """The shipped export whose session runs the network, if one does."""
        if session is not None:
            self.net, self.session = net, session
            self.precision, self.runtime = Precision.fp32, Runtime.onnx
            return
        import torch

        if net is None:
            raise ValueError("a Predictor needs a network or an onnxruntime session")
        self.net = net.to(device).eval()
        self.device = str(torch.device(device))
        self.precision = (Precision.bf16 if Precision(precision) == Precision.bf16
                          and bf16_supported(device) else Precision.fp32)
        """The precision the network runs in."""
        runtime = Runtime(runtime)
        fits = (self.device == "cpu" and self.precision == Precision.fp32
                and onnx_graph.supported(model_cfg))
        if runtime == Runtime.onnx and not fits:
            raise AeroioError("onnxruntime runs AI-IO transformers in fp32 on a CPU; this "
                              f"network is {model_cfg.kind} {model_cfg.backbone} "
                              f"({self.precision.value}, {self.device}): use torch")
        self.session = (onnx_graph.session(onnx_graph.build(self.net, model_cfg.n_motors),
                                           torch.get_num_threads())
                        if fits and runtime != Runtime.torch else None)
        self.runtime = Runtime.torch if self.session is None else Runtime.onnx
        """What runs the network."""

    @staticmethod
    def from_checkpoint(path: str, device: str = "cpu", precision: Precision = Precision.fp32,
                        runtime: Runtime = Runtime.auto) -> Predictor:
        """The network of the checkpoint ``path``. A shipped model whose export is shipped
        beside it (and holds its weights) runs that on onnxruntime without importing torch,
        where onnxruntime may run it (fp32, CPU, ``runtime`` not torch)."""
        if (device == "cpu" and Precision(precision) == Precision.fp32
                and Runtime(runtime) != Runtime.torch):
            shipped = _shipped(path)
            if shipped is not None:
                return shipped
        from aeroio.models.checkpoint import load_checkpoint

        ck = load_checkpoint(path)
        return Predictor(ck.model(device), ck.model_config, device, trained_collective(ck),
                         bool(ck.data.get("rotor_command", False)), precision, runtime)

    @property
    def rate(self) -> float:
        return self.cfg.rate

    def sequence(self, log, require_gt: bool = False):
        """``log`` on this network's grid: its rate, its IMU resampling and its rotor delay."""
        from aeroio.data.sequence import from_log

        return from_log(log, self.rate, require_gt, self.cfg.imu_resampling,
                        self.cfg.rotor_delay)

    @property
    def window(self) -> int:
        return self.cfg.window

    def predict(self, seq: Sequence, stride: int = 1, batch: int | None = None) -> Predictions:
        """Predict at every ``stride``-th window end of ``seq`` (resampled at the model's rate),
        ``batch`` windows per forward pass (default :data:`BATCH` for the device)."""
        if abs(seq.rate - self.rate) > 1e-9:
            raise AeroioError(f"sequence {seq.name} is at {seq.rate} Hz, the model at "
                              f"{self.rate} Hz")
        if seq.imu_resampling != self.cfg.imu_resampling:
            raise AeroioError(f"sequence {seq.name} has its IMU resampled by "
                              f"{seq.imu_resampling.value}, the model by "
                              f"{self.cfg.imu_resampling.value} (Predictor.sequence)")
        if self.cfg.uses_rotors and seq.rotor_delay != self.cfg.rotor_delay:
            raise AeroioError(f"sequence {seq.name} has its rotor telemetry advanced by "
                              f"{seq.rotor_delay:g} s, the model by {self.cfg.rotor_delay:g} s "
                              "(Predictor.sequence)")
        if self.cfg.uses_rotors and not seq.has_rotors:
            raise AeroioError(f"{seq.name}: this model needs rotor speeds; the log has none")
        if self.cfg.uses_rotors and seq.command != self.trained_command:
            raise AeroioError(f"{seq.name}: " + rotor_kind_mismatch(self.trained_command,
                                                                     seq.command, "the log"))
        if self.cfg.per_motor and seq.rotor.shape[1] != self.cfg.n_motors:
            raise AeroioError(f"{seq.name}: the log has {seq.rotor.shape[1]} rotors, the model "
                              f"was trained for {self.cfg.n_motors}")
        if seq.t.size < self.window:
            raise AeroioError(f"{seq.name}: {seq.t.size / self.rate:.2f} s of data, shorter than "
                              f"the model's {self.window / self.rate:.1f} s window")
        ws = WindowSet([seq], WindowConfig(rate=self.rate, length=self.window, stride=stride))
        batch = batch or BATCH[self.device.startswith("cuda")]
        means, logs = [], []
        for i in range(0, len(ws), batch):
            b = ws.batch(np.arange(i, min(i + batch, len(ws))))
            if self.session is not None:
                mean, logsig = self.session.run(None, {k: b[k] for k in
                                                       ("acc", "gyr", "rotor", "q")})
            else:
                mean, logsig = self._torch(b)
            means.append(mean)
            logs.append(logsig)
        t = seq.t[ws.ends]
        return Predictions(t, np.concatenate(means).astype(np.float64),
                           np.exp(np.concatenate(logs)).astype(np.float64), self.cfg.target,
                           (self.window - 1) / self.rate)

    def _torch(self, b: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(mean, log σ) (B, 3) of one batch of windows by torch, in its precision."""
        import torch

        net, kind = self.net, torch.device(self.device).type
        if net is None:  # only a session runs without one, and then torch does not
            raise ValueError("this Predictor has no torch network")
        with torch.no_grad(), torch.autocast(kind, dtype=torch.bfloat16,
                                             enabled=self.precision == Precision.bf16):
            out = net(*(torch.from_numpy(b[k]).to(self.device) for k in
                             ("acc", "gyr", "rotor", "q")))
        m, s = out[0].float(), out[1].float()
        if m.ndim == 3:  # offline (dense) models: take the last token online
            m, s = m[:, -1], s[:, -1]
        return m.cpu().numpy(), s.cpu().numpy()


def _shipped(path: str | Path) -> Predictor | None:
    """The predictor of a shipped model's shipped export, if it holds the checkpoint's weights
    and says what the network needs (an export from before ``aeroio_rotor_collective``: None)."""
    import json

    from aeroio.models import onnx_graph
    from aeroio.models.config import ModelConfig
    from aeroio.models.shipped import export_beside, holds

    export = export_beside(path)
    if export is None:
        return None
    session = onnx_graph.session(str(export), None)
    meta = session.get_modelmeta().custom_metadata_map
    if not holds(meta, path) or "aeroio_rotor_collective" not in meta:
        return None
    cfg = ModelConfig(**json.loads(meta["aeroio_model_config"]))
    coll = {"": None, "true": True, "false": False}[meta["aeroio_rotor_collective"]]
    p = Predictor(None, cfg, "cpu", coll, meta.get("aeroio_rotor_command") == "true",
                  session=session)
    p.export = export
    return p


def velocity_rmse(predictor: Predictor, seqs, axes=(0, 1, 2)) -> float:
    """sqrt(mean |v̂ − v|²) of a body-velocity network over the given body ``axes`` (m/s) at every
    window end of ``seqs`` (sequences shorter than one window are skipped)."""
    errs = []
    for s in seqs:
        if len(s) < predictor.window:
            continue
        p = predictor.predict(s)
        ws = WindowSet([s], WindowConfig(rate=predictor.rate, length=predictor.window))
        errs.append((p.mean - s.v_b[ws.ends])[:, list(axes)])
    if not errs:
        raise AeroioError("no sequence is as long as the network's window")
    e = np.concatenate(errs)
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
