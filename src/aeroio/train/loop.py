"""The training loop: Huber then Gaussian NLL, Adam, an optional learning-rate schedule that is
stepped every epoch, best checkpoint on validation velocity RMSE, per-epoch CSV (and TensorBoard
with the optional extra), exact resume, DistributedDataParallel under ``torchrun``."""

from __future__ import annotations

import csv
import functools
import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from aeroio.data.sequence import Sequence
from aeroio.data.splits import split_by_fraction
from aeroio.data.windows import WindowConfig, WindowSet
from aeroio.errors import AeroioError
from aeroio.models import build_model
from aeroio.models.checkpoint import load_checkpoint, load_weights, save_checkpoint
from aeroio.models.config import Target
from aeroio.train.config import TrainConfig
from aeroio.train.losses import gaussian_nll, huber
from aeroio.train.sources import Source

METRICS = ("epoch", "loss_kind", "train_loss", "val_rmse", "val_nll", "lr", "windows")


def data_hash(seqs: dict[str, list[Sequence]]) -> str:
    """SHA-256 over the split assignment and every sequence's array digest."""
    h = hashlib.sha256()
    for split in sorted(seqs):
        for s in seqs[split]:
            h.update(f"{split}:{s.digest()}".encode())
    return h.hexdigest()


def prepare_data(cfg: TrainConfig, fits: list[dict] | None = None) -> dict[str, list[Sequence]]:
    """Read the configured sources and split them. With a velocity reference other than motion
    capture as it is, each log is cut into its splits first and then conditioned (degraded,
    latency compensated, noise carried; :mod:`aeroio.data.reference`); what was applied to each
    is appended to ``fits``."""
    from aeroio.train import sources

    root = Path(cfg.data.root)
    out: dict[str, list[Sequence]] = {"train": [], "val": [], "test": []}
    if not cfg.data.sources:
        raise AeroioError("the training config names no data sources")
    if not cfg.data.reference.is_truth:
        return _prepare_reference(cfg, [] if fits is None else fits)
    train_src: list[Source] = []  # the source of each training sequence
    for src in cfg.data.sources:
        seqs = sources.load(src, cfg.data.rate, root, str(cfg.data.reference.source),
                            cfg.model.imu_resampling, cfg.model.rotor_delay)
        parts = (split_by_fraction(seqs, cfg.data.fractions) if src.split is None
                 else {src.split: seqs})
        for k, v in parts.items():
            if src.keeps(k):
                out[k] += v
                if k == "train":
                    train_src += [src] * len(v)
    out["train"] = with_shares(out["train"], train_src, cfg.data.sources)
    return out


def with_shares(seqs: list[Sequence], srcs: list[Source], sources: tuple[Source, ...]
                ) -> list[Sequence]:
    """The training sequences ``seqs``, each read from ``srcs``' source, carrying their
    source's share of each epoch, spread over that source's sequences by length (unchanged
    where it has none); a source of ``sources`` with a share must have training sequences."""
    out = list(seqs)
    for src in sources:
        if src.share is None:
            continue
        mine = [i for i, s in enumerate(srcs) if s is src]
        if not mine:
            raise AeroioError(f"data source {src.path!r} has a share but no training data")
        total = sum(len(seqs[i]) for i in mine)
        for i in mine:
            out[i] = replace(seqs[i], share=src.share * len(seqs[i]) / total)
    return out


def window_weights(windows: WindowSet) -> np.ndarray | None:
    """(len(windows),) probability of drawing each training window, from its sequence's
    :attr:`~aeroio.data.sequence.Sequence.share` (the rest of an epoch split alike over the
    windows of sequences without one); None when no sequence has a share (every window
    alike)."""
    shares = [s.share for s in windows.usable]
    if all(x is None for x in shares):
        return None
    counts = np.bincount(windows.seq_id, minlength=len(shares)).astype(float)
    free = sum(c for c, x in zip(counts, shares, strict=True) if x is None)
    rest = 1.0 - sum(x for x in shares if x is not None)
    if free and rest <= 1e-9:
        raise AeroioError("the data sources' shares sum to 1 and leave nothing for the "
                          "sources without a share")
    per = np.array([(rest / free if free else 0.0) if x is None else x / max(c, 1.0)
                    for c, x in zip(counts, shares, strict=True)])
    w = per[windows.seq_id]
    return w / w.sum()


def _prepare_reference(cfg: TrainConfig, fits: list[dict]) -> dict[str, list[Sequence]]:
    from aeroio.data import reference
    from aeroio.data.sequence import from_log
    from aeroio.data.splits import split_in_time
    from aeroio.train import sources

    ref, d = cfg.data.reference, cfg.data
    on_grid = functools.partial(from_log, rate=d.rate, imu=cfg.model.imu_resampling,
                                rotor_delay=cfg.model.rotor_delay)  # the network's grid
    logs = [(src, src.read(p, str(ref.source))) for src in d.sources
            for p in sources.expand(src, Path(d.root))]
    refs = [reference.degrade(log, ref) for _, log in logs]
    # whole flights are conditioned (latency and noise estimated) before they are cut
    est: list = [None] * len(refs)
    pool = None
    if "auto" in (ref.latency, ref.noise):
        for i, r in enumerate(refs):
            if r.duration >= reference.MIN_SPAN:
                est[i] = reference.estimate(r)
        pool = reference.pooled(est, "training data")
    out: dict[str, list[Sequence]] = {"train": [], "val": [], "test": []}
    train_src: list[Source] = []  # the source of each training part
    for (src, log), r, fit in zip(logs, refs, est, strict=True):
        cond, applied = reference.compensate(r, ref, fit or pool)
        fits.append({"log": log.name, "estimated": fit is not None, **applied})
        # one grid (the flight's own) cuts both the conditioned reference and the truth
        grid = None if src.split else on_grid(log, require_gt=False).t
        parts = ({src.split: cond} if src.split else
                 split_in_time(cond, d.fractions, d.rate, grid=grid))
        truth = ({src.split: log} if src.split else
                 split_in_time(log, d.fractions, d.rate, grid=grid))
        for split, part in parts.items():
            if not src.keeps(split):
                continue
            if split == "test" and ref.degrade is not None:  # scored against the truth
                out[split].append(on_grid(truth[split]))
                continue
            out[split].append(reference.mark(on_grid(part), part, ref,
                                             np.asarray(applied["noise"])))
            if split == "train":
                train_src.append(src)
    out["train"] = with_shares(out["train"], train_src, d.sources)
    return out


def _target(batch: dict[str, torch.Tensor], cfg: TrainConfig, offset: int) -> torch.Tensor:
    m = cfg.model
    if m.target == Target.dp_w:
        return batch["p"][:, -1] - batch["p"][:, 0]
    if m.dense:
        return batch["v_b"][:, offset:]
    return batch["v_b"][:, -1]


def _target_var(batch: dict[str, torch.Tensor], cfg: TrainConfig, offset: int
                ) -> torch.Tensor | None:
    """The reference's own variance at the targets (None: exact reference)."""
    if "ref_var" not in batch or cfg.model.target == Target.dp_w:
        return None
    return batch["ref_var"][:, offset:] if cfg.model.dense else batch["ref_var"][:, -1]


def _velocity_scale(cfg: TrainConfig) -> float:
    """Divide prediction errors by this to get m/s (displacement targets span the window)."""
    if cfg.model.target == Target.dp_w:
        return (cfg.model.window - 1) / cfg.model.rate
    return 1.0


def _to_tensors(b: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v).to(device) for k, v in b.items()}


def _augment(b: dict[str, np.ndarray], cfg: TrainConfig, rng: np.random.Generator) -> None:
    n = b["acc"].shape[0]
    if cfg.augment_acc_bias:
        b["acc"] += rng.normal(0, cfg.augment_acc_bias, (n, 1, 3)).astype(np.float32)
    if cfg.augment_gyr_bias:
        b["gyr"] += rng.normal(0, cfg.augment_gyr_bias, (n, 1, 3)).astype(np.float32)
    if cfg.augment_acc_noise:
        b["acc"] += rng.normal(0, cfg.augment_acc_noise, b["acc"].shape).astype(np.float32)
    if cfg.augment_gyr_noise:
        b["gyr"] += rng.normal(0, cfg.augment_gyr_noise, b["gyr"].shape).astype(np.float32)
    if cfg.augment_mirror is not None:  # the left-right mirror image: y → −y; ω axial
        flip = np.flatnonzero(rng.random(n) < 0.5)
        b["acc"][flip, :, 1] *= -1
        b["gyr"][flip, :, 0] *= -1
        b["gyr"][flip, :, 2] *= -1
        b["v_b"][flip, :, 1] *= -1
        b["rotor"][flip] = b["rotor"][flip][:, :, list(cfg.augment_mirror)]


def training_loss(pred: torch.Tensor, logsig: torch.Tensor, tgt: torch.Tensor, cfg: TrainConfig,
                  use_nll: bool, tgt_var: torch.Tensor | None = None) -> torch.Tensor:
    """Huber, the Gaussian NLL (joint) or Huber + NLL on the detached mean (detached; the model's
    ``sigma_stop_grad`` keeps the NLL's gradient out of the features). ``tgt_var``: the
    target's own variance, added to σ² in the NLL."""
    if use_nll and cfg.nll_mode == "detached":
        return huber(pred, tgt, cfg.huber_delta) + gaussian_nll(pred.detach(), logsig, tgt,
                                                                tgt_var)
    if use_nll:
        return gaussian_nll(pred, logsig, tgt, tgt_var)
    # the σ head joins with zero weight so that DDP sees every parameter used
    return huber(pred, tgt, cfg.huber_delta) + 0.0 * logsig.sum()


def _forward(net: torch.nn.Module, b: dict[str, torch.Tensor]) -> tuple[torch.Tensor, ...]:
    return net(b["acc"], b["gyr"], b["rotor"], b["q"])


@dataclass
class RunResult:
    """What :func:`train` returns."""

    out_dir: Path
    best_val_rmse: float
    best_epoch: int
    history: list[dict]


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise AeroioError("--device cuda requested but no CUDA device is available")
    return torch.device(name)


def _dist() -> tuple[int, int]:
    """(rank, world size); initialises the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    if world > 1:
        return torch.distributed.get_rank(), world
    return 0, 1


def _scheduler(opt: torch.optim.Optimizer, cfg: TrainConfig):
    if cfg.lr_schedule == "none":
        return None
    if cfg.lr_schedule == "cosine":
        return torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(cfg.epochs, 1),
                                                          eta_min=0.05 * cfg.lr)
    if cfg.lr_schedule == "step":
        return torch.optim.lr_scheduler.StepLR(opt, step_size=cfg.step_every, gamma=0.5)
    raise AeroioError(f"unknown lr_schedule {cfg.lr_schedule!r} (none, cosine, step)")


@torch.no_grad()
def evaluate(net: torch.nn.Module, windows: WindowSet, cfg: TrainConfig, device: torch.device,
             stride: int = 1, batch: int = 1024) -> tuple[float, float]:
    """Validation velocity RMSE, sqrt(mean |v̂ − v|²) over all three axes (m/s, the AVE
    definition), and the NLL over every ``stride``-th window."""
    net.eval()
    idx = np.arange(0, len(windows), stride)
    se, nll, n = 0.0, 0.0, 0
    scale = _velocity_scale(cfg)
    for i in range(0, idx.size, batch):
        b = _to_tensors(windows.batch(idx[i:i + batch]), device)
        pred, logsig = _forward(net, b)
        offset = getattr(net, "offset", 0)
        tgt = _target(b, cfg, offset)
        se += float((((pred - tgt) / scale) ** 2).sum())
        nll += float(gaussian_nll(pred, logsig, tgt, _target_var(b, cfg, offset))) * pred.shape[0]
        n += tgt.numel() // 3
    return math.sqrt(se / max(n, 1)), nll / max(n, 1)


class Trainer:
    """One training run, in the order it happens: :meth:`__init__` sets up (data, windows,
    model, optimiser, schedule, EMA, resume state), :meth:`run` loops :meth:`epoch` (one pass
    over the training windows), :meth:`validate` and :meth:`checkpoint`. :func:`train` is the
    function form."""

    def __init__(self, cfg: TrainConfig, out_dir: str | Path, *, resume: bool = False,
                 init_from: str | Path | None = None,
                 data: dict[str, list[Sequence]] | None = None,
                 progress: Callable[[str, int, int, int, int], None] | None = None) -> None:
        if cfg.model.members != 1:
            raise AeroioError("an ensemble is trained one member at a time (one seed per run), "
                              "then combined with `aeroio ensemble`")
        self.cfg, self.out, self.progress = cfg, Path(out_dir), progress
        self.rank, self.world = _dist()
        self.device = _device(cfg.device)
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        if cfg.batch_size % self.world:
            raise AeroioError(f"batch_size {cfg.batch_size} is not divisible by {self.world} "
                              "processes")
        self.fits: list[dict] = []
        seqs = data if data is not None else prepare_data(cfg, self.fits)
        other = [s.name for v in seqs.values() for s in v
                 if s.imu_resampling != cfg.model.imu_resampling]
        if other:
            raise AeroioError(f"sequence {other[0]} has its IMU resampled otherwise than the "
                              f"model's {cfg.model.imu_resampling.value}")
        other = [s.name for v in seqs.values() for s in v
                 if s.rotor_delay != cfg.model.rotor_delay]
        if other:
            raise AeroioError(f"sequence {other[0]} has its rotor telemetry advanced otherwise "
                              f"than the model's rotor_delay {cfg.model.rotor_delay:g} s")
        self.seqs = seqs
        wcfg = WindowConfig(rate=cfg.data.rate, length=cfg.model.window, mode=cfg.window_mode)
        self.train_w = WindowSet(seqs["train"], wcfg)
        self.val_w = WindowSet(seqs["val"] or seqs["train"], wcfg)
        self.window_p = window_weights(self.train_w)
        if cfg.model.per_motor and cfg.model.n_motors != self.train_w.n_motors:
            raise AeroioError(f"model expects {cfg.model.n_motors} motors, data has "
                              f"{self.train_w.n_motors}")
        if cfg.model.uses_rotors and not self.train_w.has_rotors:
            raise AeroioError("this model needs rotor speeds but some training logs have none")
        self.rotor_mean, self.rotor_std = self.train_w.rotor_stats()
        drag = None
        if cfg.model.physics == "drag-residual":
            from aeroio.models.physics import fit_drag

            drag = fit_drag(seqs["train"], cfg.model.drag_samples)
        torch.manual_seed(cfg.seed)
        self.net = build_model(cfg.model, self.rotor_mean, self.rotor_std, drag).to(self.device)
        self.dhash = data_hash(seqs)
        self.start_epoch, self.best, self.best_epoch = 1, math.inf, 0
        self.history: list[dict] = []
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr,
                                    weight_decay=cfg.weight_decay)
        self.sched = _scheduler(self.opt, cfg)
        self.init_candidate = False
        if init_from is not None and not resume:
            # fine-tuning keeps the pretrained network, including its frozen rotor statistics
            src = load_checkpoint(init_from).data
            load_weights(self.net, src["model_state"], str(init_from))
            self.init_candidate = _sigma_trained(src)
            if cfg.model.uses_rotors and bool(src.get("rotor_command", False)) \
                    != self.train_w.command:
                # another rotor input (speeds ↔ commands): its z-scores start from the same
                # weights, but under this data's statistics; the start is no candidate
                _renormalise_rotors(self.net, self.rotor_mean, self.rotor_std)
                self.init_candidate = False
        self.ema = None
        if cfg.ema_decay:
            from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

            self.ema = AveragedModel(self.net, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema_decay),
                                     use_buffers=True)
        if resume:
            self._resume()
        self.model: torch.nn.Module = self.net
        if self.world > 1:
            self.model = torch.nn.parallel.DistributedDataParallel(self.net)
        self.tb = None
        if self.rank == 0:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "config.json").write_text(cfg.to_json())
            try:  # optional extra (aeroio[tensorboard]); metrics.csv holds the same curves
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(self.out / "tb"))
            except ImportError:
                pass

    def _resume(self) -> None:
        cfg, last = self.cfg, self.out / "last.pt"
        ck = load_checkpoint(last)
        # the number of epochs may grow (extending a finished run); nothing else may change
        was = {**TrainConfig.from_dict(ck.data["config"]).to_dict(), "epochs": cfg.epochs}
        if was != cfg.to_dict():
            raise AeroioError(f"{last}: configuration differs from the one given; resume needs "
                              "the same config (only --epochs may grow)")
        if cfg.epochs < ck.data["epoch"]:
            raise AeroioError(f"{last}: already at epoch {ck.data['epoch']}, more than "
                              f"--epochs {cfg.epochs}")
        if ck.data["data_hash"] != self.dhash:
            raise AeroioError(f"{last}: training data changed since the checkpoint")
        self.net.load_state_dict(ck.data.get("raw_state") or ck.data["model_state"])
        if self.ema is not None:
            self.ema.module.load_state_dict(ck.data["model_state"])
            self.ema.n_averaged.fill_(int(ck.data["ema_n"]))
        self.opt.load_state_dict(ck.data["optimizer"])
        if self.sched is not None:
            self.sched.load_state_dict(ck.data["scheduler"])
            if hasattr(self.sched, "T_max"):
                self.sched.T_max = max(cfg.epochs, 1)  # an extended cosine spans the new length
        torch.set_rng_state(ck.data["torch_rng"])
        self.start_epoch = ck.data["epoch"] + 1
        self.best, self.best_epoch = ck.data["best_val_rmse"], ck.data["best_epoch"]
        self.history = ck.data["history"]

    @property
    def used(self) -> torch.nn.Module:
        """The weights that are validated and saved (the EMA's when on)."""
        return self.net if self.ema is None else self.ema.module

    def order(self, epoch: int) -> np.ndarray:
        """The training windows of ``epoch`` (1-based), in the order they are trained on: a
        permutation (its first ``max_windows_per_epoch``), or drawn with replacement by the
        sources' shares."""
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, epoch])
        n = len(self.train_w)
        if self.window_p is not None:
            return rng.choice(n, cfg.max_windows_per_epoch or n, p=self.window_p)
        return rng.permutation(n)[: cfg.max_windows_per_epoch or n]

    def epoch(self, epoch: int) -> tuple[float, int]:
        """Train one epoch (1-based); returns (mean training loss, windows seen)."""
        cfg, net = self.cfg, self.net
        use_nll = epoch >= cfg.nll_from_epoch
        order = self.order(epoch)
        n_steps = order.size // cfg.batch_size
        per = cfg.batch_size // self.world
        offset = getattr(net, "offset", 0)
        self.model.train()
        # detached NLL: σ is trained by the NLL alone on the velocity features, whose training
        # stays with the Huber loss (the NLL's gradient would reshape them for confidence)
        net.sigma_stop_grad = use_nll and cfg.nll_mode == "detached"
        total = 0.0
        for step in range(n_steps):
            glob_idx = order[step * cfg.batch_size:(step + 1) * cfg.batch_size]
            b_np = self.train_w.batch(glob_idx)
            _augment(b_np, cfg, np.random.default_rng([cfg.seed, epoch, step]))
            b_np = {k: v[self.rank * per:(self.rank + 1) * per] for k, v in b_np.items()}
            b = _to_tensors(b_np, self.device)
            pred, logsig = _forward(self.model, b)
            loss = training_loss(pred, logsig, _target(b, cfg, offset), cfg, use_nll,
                                 _target_var(b, cfg, offset))
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
            self.opt.step()
            if self.ema is not None:
                self.ema.update_parameters(net)
            total += loss.item()
            if self.progress and self.rank == 0:
                self.progress(f"epoch {epoch}/{cfg.epochs}", step + 1, n_steps,
                              (epoch - 1) * n_steps + step + 1, cfg.epochs * n_steps)
        net.sigma_stop_grad = False
        return total / max(n_steps, 1), int(order.size)

    def validate(self) -> tuple[float, float]:
        """Validation velocity RMSE (m/s) and NLL of the weights that are saved."""
        return evaluate(self.used, self.val_w, self.cfg, self.device,
                        stride=self.cfg.val_stride)

    def checkpoint(self, epoch: int, row: dict, improved: bool) -> None:
        """``last.pt`` (and ``best.pt`` when ``improved``), metrics.csv and TensorBoard."""
        if self.rank != 0:
            return
        payload = {"config": self.cfg.to_dict(), "model_state": self.used.state_dict(),
                   "epoch": epoch, "data_hash": self.dhash, "best_val_rmse": self.best,
                   "best_epoch": self.best_epoch, "history": self.history,
                   "optimizer": self.opt.state_dict(),
                   "scheduler": None if self.sched is None else self.sched.state_dict(),
                   "torch_rng": torch.get_rng_state(),
                   "rotor_stats": {"mean": self.rotor_mean.tolist(),
                                   "std": self.rotor_std.tolist()},
                   "rotor_collective": bool(all(s.collective for s in self.seqs["train"])),
                   "rotor_command": self.train_w.command,
                   "reference_fits": self.fits}
        if self.ema is not None:
            payload["raw_state"] = self.net.state_dict()
            payload["ema_n"] = int(self.ema.n_averaged)
        save_checkpoint(self.out / "last.pt", payload)
        if improved:
            save_checkpoint(self.out / "best.pt", payload)
        _write_metrics(self.out / "metrics.csv", self.history)
        if self.tb is not None:
            for k in ("train_loss", "val_rmse", "val_nll", "lr"):
                self.tb.add_scalar(k, row[k], epoch)
            self.tb.flush()

    def run(self, max_epochs: int | None = None) -> RunResult:
        """Train from the start (or resumed) epoch to ``cfg.epochs`` (or ``max_epochs``)."""
        cfg = self.cfg
        last = min(cfg.epochs, max_epochs) if max_epochs else cfg.epochs
        if self.init_candidate and self.start_epoch == 1:
            # epoch 0: the pretrained network itself competes for best.pt (its σ head is
            # trained), so fine-tuning never returns a network worse on validation
            rmse, nll = self.validate()
            row = {"epoch": 0, "loss_kind": "init", "train_loss": math.nan, "val_rmse": rmse,
                   "val_nll": nll, "lr": self.opt.param_groups[0]["lr"], "windows": 0}
            self.history.append(row)
            self.best, self.best_epoch = rmse, 0
            self.checkpoint(0, row, True)
        for epoch in range(self.start_epoch, last + 1):
            use_nll = epoch >= cfg.nll_from_epoch
            loss, windows = self.epoch(epoch)
            lr = self.opt.param_groups[0]["lr"]
            if self.sched is not None:
                self.sched.step()
            rmse, nll = self.validate()
            row = {"epoch": epoch, "loss_kind": "nll" if use_nll else "huber",
                   "train_loss": loss, "val_rmse": rmse, "val_nll": nll, "lr": lr,
                   "windows": windows}
            self.history.append(row)
            # the best checkpoint is chosen on validation velocity RMSE, among the epochs whose
            # σ head has been trained (the filter needs it) once the NLL phase has begun — and
            # the pretrained network of epoch 0, whose σ head was
            if use_nll and 0 < self.best_epoch < cfg.nll_from_epoch:
                self.best = math.inf
            improved = rmse < self.best or cfg.final_fit  # a final fit keeps the last epoch
            if improved:
                self.best, self.best_epoch = rmse, epoch
            self.checkpoint(epoch, row, improved)
            if not math.isfinite(loss):
                raise AeroioError(f"training diverged at epoch {epoch}: the loss is {loss} "
                                  f"(lower lr, now {cfg.lr:g})")
        if self.tb is not None:
            self.tb.close()
        if self.rank == 0:
            (self.out / "result.json").write_text(json.dumps(
                {"best_val_rmse": self.best, "best_epoch": self.best_epoch,
                 "data_hash": self.dhash, "epochs_run": len(self.history),
                 "reference_fits": self.fits}, indent=1))
        return RunResult(self.out, self.best, self.best_epoch, self.history)


def _sigma_trained(ck: dict) -> bool:
    """Whether a checkpoint's σ head was trained: its best epoch was one of the NLL phase
    (training runs record it; a checkpoint without a history is taken as not)."""
    rows = [r for r in ck.get("history", []) if r.get("epoch") == ck.get("best_epoch")]
    return bool(rows) and rows[0].get("loss_kind") in ("nll", "init")


def train(cfg: TrainConfig, out_dir: str | Path, *, resume: bool = False,
          init_from: str | Path | None = None,
          data: dict[str, list[Sequence]] | None = None,
          max_epochs: int | None = None,
          progress: Callable[[str, int, int, int, int], None] | None = None) -> RunResult:
    """Train ``cfg`` into ``out_dir`` (``last.pt``, ``best.pt``, ``config.json``,
    ``metrics.csv``, ``tb/``). ``resume`` continues from ``out_dir/last.pt``; ``init_from``
    starts from another checkpoint's weights (fine-tuning); ``data`` overrides the configured
    sources (already split); ``max_epochs`` stops early (the schedule still spans
    ``cfg.epochs``). ``progress(description, step, steps, run_step, run_steps)`` is called after
    every training step (run_* count over all ``cfg.epochs``). See :class:`Trainer`."""
    return Trainer(cfg, out_dir, resume=resume, init_from=init_from, data=data,
                   progress=progress).run(max_epochs)


def _renormalise_rotors(net: torch.nn.Module, mean: np.ndarray, std: np.ndarray) -> None:
    """Set the frozen rotor statistics of ``net`` (its ``rotor_norm``) to ``mean``, ``std``."""
    norm = getattr(net, "rotor_norm", None)
    if norm is None:
        return
    fresh = type(norm)(len(mean), norm.collective, mean, std)  # RotorNorm reduces to its width
    norm.mean.copy_(fresh.mean)
    norm.std.copy_(fresh.std)


def _write_metrics(path: Path, history: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=METRICS)
        w.writeheader()
        w.writerows(history)
