"""Evaluation plots (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aeroio.eval.metrics import gt_at, overlap
from aeroio.log.types import GroundTruth


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def velocity(t: np.ndarray, v: np.ndarray, sigma: np.ndarray | None, gt: GroundTruth,
             path: Path, title: str, body: bool = True) -> Path:
    """Velocity per axis (body frame when ``body``) against ground truth with a ±σ band."""
    from scipy.spatial.transform import Rotation

    plt = _plt()
    _, qg, vg = gt_at(gt, t)
    if body:
        vg = Rotation.from_quat(qg).inv().apply(vg)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t - t[0], vg[:, j], "k", lw=1.0, label="ground truth")
        ax.plot(t - t[0], v[:, j], "C0", lw=0.8, label="estimate")
        if sigma is not None:
            ax.fill_between(t - t[0], v[:, j] - sigma[:, j], v[:, j] + sigma[:, j], color="C0",
                            alpha=0.25, lw=0, label="±σ")
        ax.set_ylabel(f"v{'xyz'[j]} {'body' if body else 'world'} [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=3, fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectories(estimates: dict[str, tuple[np.ndarray, np.ndarray]], gt: GroundTruth,
                 path: Path, title: str) -> Path:
    """Top view and 3-D view of every method's positions (t, p) against ground truth."""
    plt = _plt()
    fig = plt.figure(figsize=(13, 6))
    ax1 = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    for ax in (ax1, ax2):
        args = (gt.p[:, 0], gt.p[:, 1]) + ((gt.p[:, 2],) if ax is ax2 else ())
        ax.plot(*args, "k", lw=1.5, label="ground truth")
    for i, (name, (_, p)) in enumerate(estimates.items()):
        ax1.plot(p[:, 0], p[:, 1], f"C{i}", lw=1.0, label=name)
        ax2.plot(p[:, 0], p[:, 1], p[:, 2], f"C{i}", lw=1.0)
    # frame the ground truth (with a margin): a method that drifts away leaves the picture
    # instead of shrinking everything else to a dot
    lo, hi = gt.p.min(axis=0), gt.p.max(axis=0)
    pad = 0.3 * max(float(np.max(hi - lo)), 1.0)
    ax1.set_xlim(lo[0] - pad, hi[0] + pad)
    ax1.set_ylim(lo[1] - pad, hi[1] + pad)
    ax2.set_xlim(lo[0] - pad, hi[0] + pad)
    ax2.set_ylim(lo[1] - pad, hi[1] + pad)
    ax2.set_zlim(lo[2] - pad, hi[2] + pad)
    ax1.set_aspect("equal", adjustable="box")
    ax1.set_xlabel("x [m]")
    ax1.set_ylabel("y [m]")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax1.set_title(f"{title}: top view")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_zlabel("z [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def errors(estimates: dict[str, tuple[np.ndarray, np.ndarray]], gt: GroundTruth, path: Path,
           title: str) -> Path:
    """Position error norm over time for every method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4))
    for i, (name, (t, p)) in enumerate(estimates.items()):
        keep = overlap(t, gt)
        t, p = t[keep], p[keep]
        pg, _, _ = gt_at(gt, t)
        ax.plot(t - t[0], np.linalg.norm(p - pg, axis=1), f"C{i}", lw=1.0, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|position error| [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def calibration(t: np.ndarray, err: np.ndarray, sigma: np.ndarray, path: Path, title: str
                ) -> Path:
    """Uncertainty calibration of a velocity estimate: histogram of normalised errors e/σ per
    axis against the standard normal, and NEES eᵀΣ⁻¹e over time against the χ²(3) 95 % band."""
    from scipy.stats import chi2, norm

    plt = _plt()
    z = err / sigma
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4))
    x = np.linspace(-5, 5, 201)
    for j in range(3):
        a1.hist(np.clip(z[:, j], -5, 5), bins=60, range=(-5, 5), density=True, alpha=0.35,
                label=f"{'xyz'[j]} (std {z[:, j].std():.2f})")
    a1.plot(x, norm.pdf(x), "k", lw=1.5, label="N(0, 1)")
    a1.set_xlabel("error / σ")
    a1.legend(fontsize=8)
    a1.set_title(f"{title}: normalised errors")
    nees = np.sum(z**2, axis=1)
    a2.plot(t - t[0], nees, lw=0.6, label="NEES")
    lo, hi = chi2.ppf([0.025, 0.975], 3)
    a2.axhspan(lo, hi, color="C2", alpha=0.2, label="χ²(3) 95 %")
    a2.axhline(3, color="C2", lw=1)
    a2.set_yscale("log")
    a2.set_xlabel("t [s]")
    a2.set_title(f"mean NEES {nees.mean():.2f} (ideal 3)")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def spectra(f: np.ndarray, psds: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """Power spectral densities ((m/s²)²/Hz) against frequency f (Hz), log scales."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    sel = f > 0
    for label, p in psds.items():
        ax.loglog(f[sel], p[sel], lw=1, label=label)
    ax.axvspan(6.0, 40.0, color="0.9", zorder=0, label="compared band")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD [(m/s²)²/Hz]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
