"""ONNX export with the rotor normalisation baked in (it lives in the network's frozen buffers)
and a dynamic batch axis: AI-IO transformers as aeroio's compact graph
(:mod:`aeroio.models.onnx_graph`), other networks through torch's exporter."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from aeroio.errors import AeroioError

OPSET = 18
"""The opset torch's exporter writes (the compact graph's: ``models.onnx_graph.OPSET``)."""


def export_onnx(checkpoint: str | Path, output: str | Path) -> Path:
    """Export ``checkpoint`` to ``output`` (.onnx). Inputs acc, gyr (B, L, 3), rotor (B, L, n),
    q (B, L, 4) float32 with B dynamic; outputs velocity (B, 3) and log σ (B, 3). The model
    configuration is stored in the file's metadata. AI-IO transformers (every shipped AI-IO
    model) are written as :mod:`aeroio.models.onnx_graph`'s compact graph, other networks by
    torch's exporter; the metadata's ``aeroio_graph`` says which."""
    import onnx

    from aeroio.models import onnx_graph as graph
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.models.inference import trained_collective
    from aeroio.models.shipped import sha256

    ck = load_checkpoint(checkpoint)
    cfg = ck.model_config
    net = ck.model()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    if graph.supported(cfg):
        model, how = graph.build(net, cfg.n_motors), "compact"
    else:
        model, how = _torch_export(net, cfg, checkpoint, output), "torch.onnx"
    for key, value in (("aeroio_model_config", json.dumps(asdict(cfg))),
                       ("aeroio_checkpoint", str(checkpoint)),
                       # what the rotor input is: speeds or motor commands
                       ("aeroio_rotor_command",
                        "true" if ck.data.get("rotor_command", False) else "false"),
                       ("aeroio_graph", how),
                       # what it was trained on: collective rotor data ("" unknown)
                       ("aeroio_rotor_collective", {None: "", True: "true", False: "false"}[
                           trained_collective(ck)]),
                       # which weights, whatever the file is called
                       ("aeroio_checkpoint_sha256", sha256(checkpoint))):
        meta = model.metadata_props.add()
        meta.key, meta.value = key, value
    onnx.save(model, str(output))
    return output


def _torch_export(net, cfg, checkpoint: str | Path, output: Path):
    """``net`` through torch's exporter (opset :data:`OPSET`), as an ``onnx.ModelProto``."""
    import contextlib
    import io
    import logging
    import warnings

    import onnx
    import torch

    L, n = cfg.window, cfg.n_motors
    g = torch.Generator().manual_seed(0)
    example = (torch.randn(2, L, 3, generator=g), torch.randn(2, L, 3, generator=g),
               1500 * torch.rand(2, L, n, generator=g),
               torch.nn.functional.normalize(torch.randn(2, L, 4, generator=g), dim=-1))
    batch = torch.export.Dim("batch", min=1, max=4096)
    onnx_log = logging.getLogger("torch.onnx")
    level = onnx_log.level
    onnx_log.setLevel(logging.ERROR)  # e.g. "torchvision is not installed. Skipping ..."
    try:
        # the exporter's progress lines and its FutureWarning/UserWarning chatter are not the
        # user's business; a failure still raises below
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            prog = torch.onnx.export(
                net, example, dynamo=True, opset_version=OPSET, verbose=False,
                input_names=["acc", "gyr", "rotor", "q"], output_names=["velocity", "log_sigma"],
                dynamic_shapes=({0: batch}, {0: batch}, {0: batch}, {0: batch}))
            if prog is None:
                raise RuntimeError("torch.onnx.export returned no program")
            prog.save(str(output))
    except Exception as e:  # the exporter raises many types
        raise AeroioError(f"ONNX export of {checkpoint} failed: {e}") from None
    finally:
        onnx_log.setLevel(level)
    return onnx.load(str(output))


def shipped_export(checkpoint: str | Path) -> Path | None:
    """The export shipped beside a shipped checkpoint (``weights/NAME.onnx``, made by
    ``python -m aeroio.realtime.export NAME``), if it holds exactly these weights."""
    import onnx

    from aeroio.models.shipped import export_beside, holds

    path = export_beside(checkpoint)
    if path is None:
        return None
    meta = {p.key: p.value for p in onnx.load(str(path), load_external_data=False)
            .metadata_props}
    return path if holds(meta, checkpoint) else None


def input_dims(path: str | Path) -> dict[str, list[int | str]]:
    """Input name → dimensions of an ONNX model (a string for a symbolic dimension)."""
    import onnx

    model = onnx.load(str(path))
    out = {}
    for inp in model.graph.input:
        dims = inp.type.tensor_type.shape.dim
        out[inp.name] = [d.dim_param if d.dim_param else d.dim_value for d in dims]
    return out


def max_abs_difference(checkpoint: str | Path, onnx_path: str | Path, batch: int = 8,
                       seed: int = 0) -> float:
    """Largest |torch − onnxruntime| over both outputs on random windows."""
    from aeroio.realtime.backends import OnnxBackend, TorchBackend

    tb = TorchBackend.from_checkpoint(checkpoint)
    ob = OnnxBackend(onnx_path)
    rng = np.random.default_rng(seed)
    L, n = tb.cfg.window, tb.cfg.n_motors
    q = rng.normal(size=(batch, L, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    x = [rng.normal(size=(batch, L, 3)), rng.normal(size=(batch, L, 3)) * 0.5,
         1200 + 400 * rng.random((batch, L, n)), q]
    x = [a.astype(np.float32) for a in x]
    (m1, s1), (m2, s2) = tb.predict(*x), ob.predict(*x)
    return float(max(np.abs(m1 - m2).max(), np.abs(np.log(s1) - np.log(s2)).max()))


def cache_dir() -> Path:
    """Where exports made on the fly are kept: ``$XDG_CACHE_HOME/aeroio/onnx`` (default
    ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "aeroio" / "onnx"


def cached_export(checkpoint: str | Path) -> Path:
    """The ONNX export of ``checkpoint``: the one shipped beside it (:func:`shipped_export`),
    else one made on first use (a few seconds, checked against torch) and kept in
    :func:`cache_dir` under the checkpoint's content hash, so that a live session runs on
    onnxruntime without an explicit ``aeroio export``."""
    from aeroio import __version__

    checkpoint = Path(checkpoint)
    shipped = shipped_export(checkpoint)
    if shipped is not None:  # the default model's export ships with it
        return shipped
    from aeroio.models.onnx_graph import OPSET as GRAPH_OPSET

    key = hashlib.sha256(checkpoint.read_bytes()
                         + f"{__version__}/{OPSET}/compact-{GRAPH_OPSET}".encode())
    out = cache_dir() / f"{checkpoint.stem}-{key.hexdigest()[:16]}.onnx"
    known = sorted(cache_dir().glob(f"*-{key.hexdigest()[:16]}.onnx"))  # (any name)
    if known:
        return known[0]
    tmp = _checked_export(checkpoint, out.with_name(f".{out.stem}.{os.getpid()}.onnx"))
    tmp.replace(out)  # atomic: a concurrent session sees the whole file or none
    return out


def _checked_export(checkpoint: str | Path, output: Path) -> Path:
    """:func:`export_onnx`, then removed again unless onnxruntime agrees with torch within
    1e-3 (an export that differs is an error, not a file left behind)."""
    export_onnx(checkpoint, output)
    diff = max_abs_difference(checkpoint, output)
    if not diff < 1e-3:
        output.unlink(missing_ok=True)
        raise AeroioError(f"{checkpoint}: the ONNX export differs from torch by {diff:.2g}")
    return output


def ship_export(name: str) -> Path:
    """Export the shipped model ``name`` beside its checkpoint (``weights/NAME.onnx``), checked
    against torch, so that live sessions need no export on first use."""
    from aeroio.models.shipped import shipped_checkpoint

    ck = shipped_checkpoint(name)
    return _checked_export(ck, ck.with_suffix(".onnx"))


if __name__ == "__main__":  # python -m aeroio.realtime.export NAME [NAME ...]
    import sys

    for n in sys.argv[1:]:
        print(f"wrote {ship_export(n)}")
