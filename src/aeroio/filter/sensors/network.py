"""The network's body velocity (paper eqs. 7-8): the measurement every model makes.
Its measurements come from :func:`aeroio.filter.sources.network`."""

from __future__ import annotations

from numba import njit

from aeroio.geometry import mm3, mv3, skew


@njit(cache=True, nogil=True)
def observe(R, v, p, bg, bh, z, aux, H, r):
    """h = Rᵀ v; H_θ = Rᵀ[v]×, H_v = Rᵀ (eq. 8); z (3,) m/s body."""
    RT = R.T.copy()
    H[:, 0:3] = mm3(RT, skew(v))
    H[:, 3:6] = RT
    r[:] = z - mv3(RT, v)
