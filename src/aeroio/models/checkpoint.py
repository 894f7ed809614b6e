"""Checkpoints: weights (with the frozen rotor normalisation buffers), the full configuration,
the package version, a hash of the data manifest, and the optimiser / scheduler / RNG state that
``--resume`` needs to continue with nothing lost."""

from __future__ import annotations

import io
import pickle
from dataclasses import dataclass
from pathlib import Path

import torch

from aeroio.errors import AeroioError
from aeroio.files import replacing
from aeroio.models.config import PRESET_MODELS, ModelConfig

FORMAT = "aeroio-checkpoint"
FORMAT_VERSION = 1
REQUIRED = ("format", "format_version", "aeroio_version", "config", "model_state", "epoch",
            "data_hash")


@dataclass
class Checkpoint:
    """A loaded checkpoint (see :func:`load_checkpoint`)."""

    data: dict
    path: str

    @property
    def model_config(self) -> ModelConfig:
        """The stored network architecture (the full training configuration is
        ``TrainConfig.of(checkpoint)``)."""
        m = self.data["config"].get("model", {})
        try:
            return ModelConfig(**m) if isinstance(m, dict) else PRESET_MODELS[m]
        except (TypeError, KeyError) as e:
            raise AeroioError(f"{self.path}: stored model config does not fit this aeroio: "
                              f"{e}") from None

    def model(self, device: str = "cpu"):
        """The network in eval mode with the stored weights."""
        from aeroio.models import build_model

        net = build_model(self.model_config)
        load_weights(net, self.data["model_state"], self.path)
        return net.to(device).eval()


def load_weights(net: torch.nn.Module, state: dict, path: str) -> None:
    """Load ``state`` into ``net`` or raise one line naming what does not fit."""
    want = net.state_dict()
    missing = [k for k in want if k not in state]
    extra = [k for k in state if k not in want]
    shape = [k for k in want if k in state and tuple(state[k].shape) != tuple(want[k].shape)]
    if missing or extra or shape:
        what = (f"missing {missing[0]!r}" if missing else f"unexpected {extra[0]!r}" if extra
                else f"shape of {shape[0]!r} {tuple(state[shape[0]].shape)} ≠ "
                f"{tuple(want[shape[0]].shape)}")
        raise AeroioError(f"{path}: weights do not fit the stored model config ({what}; "
                          f"{len(missing)} missing, {len(extra)} unexpected, {len(shape)} "
                          "wrong shape)")
    net.load_state_dict(state)


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    """Write atomically (temporary file + rename)."""
    from aeroio import __version__

    path = Path(path)
    data = {"format": FORMAT, "format_version": FORMAT_VERSION, "aeroio_version": __version__,
            **payload}
    with replacing(path) as tmp:
        torch.save(data, tmp)
    return path


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read and validate a checkpoint; every problem is one :class:`AeroioError` line."""
    path = Path(path)
    if not path.exists():
        raise AeroioError(f"{path}: checkpoint not found")
    try:
        raw = path.read_bytes()
        # weights_only: tensors and plain containers only, so that a checkpoint from an
        # untrusted source cannot run code while it is read (aeroio stores nothing else)
        data = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        first = str(e).splitlines()[0] if str(e) else ""
        raise AeroioError(f"{path}: refused: the checkpoint holds objects other than tensors "
                          f"and plain data (an untrusted file could run code): {first}") from None
    except Exception as e:  # torch raises many types for corrupt files
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise AeroioError(f"{path}: not a readable checkpoint (corrupt or truncated): "
                          f"{msg}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise AeroioError(f"{path}: not an aeroio checkpoint")
    if data.get("format_version") != FORMAT_VERSION:
        raise AeroioError(f"{path}: checkpoint format version {data.get('format_version')} is "
                          f"not supported (this aeroio reads {FORMAT_VERSION})")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise AeroioError(f"{path}: checkpoint is missing {', '.join(missing)}")
    state = data["model_state"]
    if not isinstance(state, dict):
        raise AeroioError(f"{path}: model_state is not a table of tensors")
    for name, w in state.items():
        if not isinstance(w, torch.Tensor):
            raise AeroioError(f"{path}: model_state[{name!r}] is not a tensor")
        if w.is_floating_point() and not bool(torch.isfinite(w).all()):
            raise AeroioError(f"{path}: weight {name!r} is not finite (NaN or inf): the "
                              "training diverged or the file is damaged")
    return Checkpoint(data, str(path))
