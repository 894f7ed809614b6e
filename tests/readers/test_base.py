"""The readers' shared conversions (aeroio.readers.base) against closed forms."""

import numpy as np
import pytest

from aeroio.readers.base import VELOCITY_CUTOFF, velocity_cutoff, velocity_from_positions


@pytest.mark.parametrize("rate, cutoff", [(16.0, 4.0), (24.0, 6.0), (100.0, VELOCITY_CUTOFF)])
def test_reference_velocity_passes_half_the_amplitude_at_its_cutoff(rate, cutoff):
    """Positions of a circle at frequency f, sampled at ``rate``: the derived velocity's amplitude
    over the true 2πf is the spline's transfer 1 / (1 + (f / f_c)⁴): 1 well below the cutoff
    (a quarter of the rate, at most 8 Hz), a half at it, under a sixth at 1.5 f_c."""
    t = np.arange(0.0, 30.0, 1.0 / rate)
    assert velocity_cutoff(t) == pytest.approx(cutoff)
    inner = slice(5 * int(rate), -5 * int(rate))  # away from the spline's ends
    for ratio in (0.125, 1.0, 1.5):
        f = ratio * cutoff
        p = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), 0 * t], 1)
        v = velocity_from_positions(t, p)
        gain = np.sqrt(np.mean(np.sum(v[inner, :2] ** 2, axis=1))) / (2 * np.pi * f)
        assert gain == pytest.approx(1 / (1 + ratio**4), abs=0.04), (rate, ratio, gain)
