"""Ablations in the manner of the paper's Sec. IV-B: model variants trained with repeated seeds on
one data set, network velocity RMSE on the test split as mean ± std, and the relative improvement
of the reference over each variant; plus a fine-tuning-versus-from-scratch curve (error against
the amount of training data)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from aeroio.data.windows import WindowConfig, WindowSet
from aeroio.errors import AeroioError
from aeroio.models.config import PRESET_MODELS
from aeroio.train.config import TrainConfig


@dataclass(frozen=True)
class AblationConfig:
    """What to ablate (a TOML file: the training options at top level plus these keys)."""

    train: TrainConfig
    variants: tuple[str, ...] = ("aiio", "aiio-tcn", "aiio-nocnn", "aiio-norotor",
                                 "aiio-offline")
    """Model presets; ``aiio-offline`` trains and infers in offline mode."""
    reference: str = "aiio"
    seeds: tuple[int, ...] = (0, 1, 2)
    finetune_from: str | None = None
    """Pretrained checkpoint for the fine-tuning curve (None: no curve)."""
    fractions: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0)
    """Fractions of each training sequence used for the curve."""
    finetune_epochs: int | None = None
    """Epochs of each curve run (default: the training config's)."""
    extra: dict = field(default_factory=dict)

    @staticmethod
    def load(path: str | Path) -> AblationConfig:
        from aeroio.files import read_toml

        path = Path(path)
        d = read_toml(path, "ablation config")
        keys = {"variants", "reference", "seeds", "finetune_from", "fractions",
                "finetune_epochs"}
        own = {k: d.pop(k) for k in list(d) if k in keys}
        for k in ("variants", "seeds", "fractions"):
            if k in own:
                own[k] = tuple(own[k])
        if own.get("finetune_from") and not Path(own["finetune_from"]).is_absolute():
            own["finetune_from"] = str(path.parent / own["finetune_from"])
        unknown = [v for v in own.get("variants", ()) if v not in PRESET_MODELS]
        if unknown:
            raise AeroioError(f"{path}: unknown variant {unknown[0]!r} "
                              f"({', '.join(PRESET_MODELS)})")
        return AblationConfig(train=TrainConfig.from_dict(d, root=path.parent.resolve()), **own)


def _variant_config(base: TrainConfig, name: str, seed: int) -> TrainConfig:
    return replace(base, model=PRESET_MODELS[name], seed=seed)


def test_rmse(run_dir: Path, cfg: TrainConfig, test) -> float:
    """Network velocity RMSE (m/s) of ``run_dir``'s best checkpoint on the test sequences, in the
    variant's own inference mode."""
    from aeroio.models.checkpoint import load_checkpoint
    from aeroio.train.loop import evaluate

    net = load_checkpoint(run_dir / "best.pt").model()
    ws = WindowSet(test, WindowConfig(rate=cfg.data.rate, length=cfg.model.window,
                                      mode=cfg.window_mode))
    import torch

    return evaluate(net, ws, cfg, torch.device("cpu"),
                    stride=1 if cfg.model.dense else cfg.val_stride)[0]


def run_ablation(cfg: AblationConfig, out: str | Path,
                 progress: Callable[[str], None] | None = None) -> dict:
    """Train every variant × seed into ``out/<variant>/seed<k>``; write ablation.md/.json (and
    the fine-tuning curve); return the summary."""
    from aeroio.train.loop import prepare_data, train

    out = Path(out)
    data = prepare_data(cfg.train)
    if not data["test"]:
        raise AeroioError("ablation needs a test split (fractions or a source with split=test)")
    if cfg.reference not in cfg.variants:
        raise AeroioError(f"reference {cfg.reference!r} is not among the variants")
    errors: dict[str, list[float]] = {}
    for name in cfg.variants:
        for seed in cfg.seeds:
            if progress:
                progress(f"{name} seed {seed}")
            tc = _variant_config(cfg.train, name, seed)
            run = out / name / f"seed{seed}"
            train(tc, run, data=data)
            errors.setdefault(name, []).append(test_rmse(run, tc, data["test"]))
    ref = float(np.mean(errors[cfg.reference]))
    summary: dict[str, Any] = {"reference": cfg.reference, "seeds": list(cfg.seeds),
                               "variants": {}}
    for name, e in errors.items():
        m = float(np.mean(e))
        summary["variants"][name] = {
            "rmse": e, "mean": m, "std": float(np.std(e)),
            # the paper's phrasing: "<reference> reduces the error by X % compared with <name>"
            "reference_improvement_pct": 100.0 * (m - ref) / m if name != cfg.reference else 0.0}
    if cfg.finetune_from:
        summary["finetune"] = _finetune_curve(cfg, data, out, progress)
    (out / "ablation.json").write_text(json.dumps(summary, indent=1))
    (out / "ablation.md").write_text(ablation_markdown(summary))
    return summary


def _finetune_curve(cfg: AblationConfig, data: dict, out: Path,
                    progress: Callable[[str], None] | None) -> dict:
    from aeroio.train.loop import train

    base = _variant_config(cfg.train, cfg.reference, cfg.seeds[0])
    if cfg.finetune_epochs:
        base = replace(base, epochs=cfg.finetune_epochs,
                       nll_from_epoch=min(base.nll_from_epoch, cfg.finetune_epochs))
    curve: dict[str, list[float]] = {"fraction": [], "seconds": [], "scratch": [],
                                     "finetuned": []}
    for f in cfg.fractions:
        part = [s.slice(0, max(round(f * len(s)), base.model.window + 1), f"[:{f}]")
                for s in data["train"]]
        sub = {"train": part, "val": data["val"], "test": data["test"]}
        curve["fraction"].append(f)
        curve["seconds"].append(float(sum(len(s) for s in part) / base.data.rate))
        for kind, init in (("scratch", None), ("finetuned", cfg.finetune_from)):
            if progress:
                progress(f"fine-tuning curve {f:.2f} {kind}")
            run = out / "finetune" / f"{kind}-{f:.2f}"
            train(base, run, data=sub, init_from=init)
            curve[kind].append(test_rmse(run, base, data["test"]))
    _plot_curve(curve, out / "finetune.png")
    return curve


def _plot_curve(curve: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(curve["seconds"], curve["scratch"], "o-", label="from scratch")
    ax.plot(curve["seconds"], curve["finetuned"], "s-", label="fine-tuned")
    ax.set_xlabel("training data [s]")
    ax.set_ylabel("test velocity RMSE [m/s]")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ablation_markdown(summary: dict) -> str:
    ref = summary["reference"]
    lines = [f"| Variant | velocity RMSE [m/s] (mean ± std over {len(summary['seeds'])} seeds) "
             f"| {ref} lower by |", "|---|---|---|"]
    for name, v in summary["variants"].items():
        imp = "–" if name == ref else f"{v['reference_improvement_pct']:.1f} %"
        lines.append(f"| {name} | {v['mean']:.3f} ± {v['std']:.3f} | {imp} |")
    if "finetune" in summary:
        c = summary["finetune"]
        lines += ["", "| training data [s] | from scratch | fine-tuned |", "|---|---|---|"]
        lines += [f"| {s:.0f} | {a:.3f} | {b:.3f} |" for s, a, b in
                  zip(c["seconds"], c["scratch"], c["finetuned"], strict=True)]
    return "\n".join(lines) + "\n"
