"""The filter's measurements: times, kinds, values and covariances, of every sensor in one set
(:mod:`aeroio.filter.kinds`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aeroio.errors import AeroioError
from aeroio.filter.kinds import DIM, Kind


def _empty(n: int, *shape: int) -> np.ndarray:
    return np.zeros((n, *shape))


@dataclass(frozen=True)
class Measurements:
    """t (M,) s; z (M, 3) (a kind of dimension m uses the first m columns; units by kind: m/s,
    m, unit field, rad/s); Sigma (M, 3, 3) their covariance; kind (M,) :class:`Kind` (default:
    all the network's body velocity); aux (M, 3) a kind's known vector (the magnetometer's
    world field); source: in words, what made them."""

    t: np.ndarray
    z: np.ndarray
    Sigma: np.ndarray
    source: str = "unknown"
    kind: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    aux: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        kind = np.asarray(self.kind, np.int64)
        if kind.size == 0 and n:
            kind = np.full(n, int(Kind.BODY_VELOCITY), np.int64)
        aux = np.asarray(self.aux, np.float64)
        if aux.size == 0:
            aux = _empty(n, 3)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "aux", aux)
        if kind.shape != (n,) or aux.shape != (n, 3) or np.shape(self.z) != (n, 3) \
                or np.shape(self.Sigma) != (n, 3, 3):
            raise AeroioError(f"measurements of {self.source}: t {np.shape(self.t)}, z "
                              f"{np.shape(self.z)}, Sigma {np.shape(self.Sigma)}, kind "
                              f"{kind.shape}, aux {aux.shape} do not agree")
        if n and (kind.min() < 0 or kind.max() >= len(Kind)):
            raise AeroioError(f"measurements of {self.source}: unknown kind {kind.max()}")

    def __len__(self) -> int:
        return int(self.t.size)

    def of(self, kind: Kind) -> Measurements:
        """The measurements of one kind."""
        keep = self.kind == int(kind)
        return Measurements(self.t[keep], self.z[keep], self.Sigma[keep], self.source,
                            self.kind[keep], self.aux[keep])

    @staticmethod
    def concat(parts: list[Measurements]) -> Measurements:
        """One set from several (in time order, stable: equal times keep the parts' order)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Measurements(np.zeros(0), _empty(0, 3), _empty(0, 3, 3), "none")
        if len(parts) == 1:
            return parts[0]
        t = np.concatenate([p.t for p in parts])
        order = np.argsort(t, kind="stable")
        return Measurements(t[order], np.concatenate([p.z for p in parts])[order],
                            np.concatenate([p.Sigma for p in parts])[order],
                            " + ".join(p.source for p in parts),
                            np.concatenate([p.kind for p in parts])[order],
                            np.concatenate([p.aux for p in parts])[order])


Item = tuple[float, Kind, np.ndarray, np.ndarray, np.ndarray]
"""One measurement as a sensor's preparer emits it: (τ s, kind, z (3,), Σ (3, 3), aux (3,)),
padded to 3 (a kind of dimension m < 3 has zeros beyond z's values and unit rows and columns of
Σ beyond its m; the kernel ignores them)."""


def item(t: float, kind: Kind, z, Sigma, aux=None) -> Item:
    """An :data:`Item` of ``kind`` at ``t`` s: z (k ≤ 3,), Sigma (m, m) or a number for m = 1."""
    m = int(DIM[kind])
    Z = np.zeros(3)
    zz = np.asarray(z, np.float64).ravel()
    Z[:zz.size] = zz
    S = np.eye(3)
    S[:m, :m] = np.asarray(Sigma, np.float64).reshape(m, m)
    return (float(t), kind, Z, S, np.zeros(3) if aux is None else np.asarray(aux, np.float64))


def from_items(items: list[Item], source: str) -> Measurements:
    """The :class:`Measurements` of emitted items (in their order)."""
    n = len(items)
    if not n:
        return Measurements.concat([])
    return Measurements(np.array([i[0] for i in items]), np.array([i[2] for i in items]),
                        np.array([i[3] for i in items]), source,
                        np.array([int(i[1]) for i in items], np.int64),
                        np.array([i[4] for i in items]))
