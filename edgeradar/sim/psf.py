"""Point-spread responses of a windowed FMCW radar, one per tensor axis.

A point scatterer does not light one cell: each axis of the radar tensor is
the FFT of a finite, windowed aperture (fast-time samples for range, chirps
for Doppler, virtual array elements for azimuth and elevation), so a scatterer
appears as the window's spectrum centred on its true position: a main lobe a
few bins wide and sidelobes that fall off away from it. Strong targets
therefore leave sidelobe ridges along every axis, which is what makes top-K%
selection on a real tensor pick up cells that are not on any object.

Power responses are normalised to 1 at the peak.

- Range and Doppler (:class:`BinResponse`): ``|W(delta)|^2`` of an
  ``aperture``-sample window ``w`` evaluated at ``delta`` bins from the peak,
  with an FFT of ``bins`` points (``bins > aperture`` = zero padding, a wider
  main lobe in bins). Doppler is circular (an aliased velocity wraps around).
- Azimuth and elevation (:class:`AngleResponse`): the array factor
  ``|sum_m w_m exp(j phi_m) exp(j pi m (u - u0))|^2`` of a half-wavelength
  uniform linear array of ``aperture`` virtual elements, ``u = sin(angle)``;
  ``phi_m`` are fixed per-element phase errors (calibration residue), which
  raise an irregular sidelobe floor as real arrays show.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from .config import AxisResponse

_TABLE_OVERSAMPLING = 64  # table points per bin (range/Doppler) - linear interpolation between them


def window(resp: AxisResponse) -> np.ndarray:
    """The aperture's real window, as ``scipy.signal.get_window`` builds it (periodic=False)."""
    name = resp.window
    if name == "taylor":
        spec: object = ("taylor", 4, resp.sidelobe_db)
    elif name == "chebwin":
        spec = ("chebwin", resp.sidelobe_db)
    else:
        spec = name
    return scipy.signal.get_window(spec, resp.aperture, fftbins=False).astype(np.float64)


class BinResponse:
    """Power response along a range or Doppler axis of ``bins`` FFT bins."""

    def __init__(self, resp: AxisResponse, bins: int, circular: bool):
        if resp.aperture > bins:
            # an aperture longer than the FFT would be truncated by the FFT itself
            resp_ap = bins
        else:
            resp_ap = resp.aperture
        w = window(AxisResponse(aperture=resp_ap, window=resp.window, sidelobe_db=resp.sidelobe_db,
                                phase_error_deg=0.0))
        n = bins * _TABLE_OVERSAMPLING
        spec = np.abs(np.fft.fft(w, n)) ** 2
        self.table = spec / spec[0]  # index k <-> delta = k / oversampling bins (periodic in bins)
        self.bins = bins
        self.circular = circular

    def __call__(self, delta: np.ndarray) -> np.ndarray:
        """Response at ``delta`` bins (any shape) from the peak."""
        delta = np.asarray(delta, dtype=np.float64)
        if self.circular:
            delta = np.mod(delta, self.bins)
        else:
            outside = np.abs(delta) >= self.bins / 2
            delta = np.mod(delta, self.bins)
        pos = delta * _TABLE_OVERSAMPLING
        i0 = np.floor(pos).astype(np.int64) % self.table.size
        frac = pos - np.floor(pos)
        i1 = (i0 + 1) % self.table.size
        out = self.table[i0] * (1 - frac) + self.table[i1] * frac
        if not self.circular:
            out = np.where(outside, 0.0, out)
        return out

    def matrix(self, positions: np.ndarray) -> np.ndarray:
        """``M[b, j] = response(b - positions[j])`` for every bin ``b``: spreads cell ``j`` into bins."""
        b = np.arange(self.bins, dtype=np.float64)[:, None]
        return self(b - np.asarray(positions, dtype=np.float64)[None, :])


class AngleResponse:
    """Array-factor power response along azimuth or elevation, as a function of ``u = sin(angle)``."""

    _TABLE_SIZE = 1 << 15  # samples of u over one period (2) of the half-wavelength array factor

    def __init__(self, resp: AxisResponse, rng: np.random.Generator):
        w = window(resp)
        phase = np.deg2rad(resp.phase_error_deg) * rng.standard_normal(resp.aperture)
        weights = w * np.exp(1j * phase)
        # AF(du) = |sum_m a_m exp(j pi m du)|^2; sampled at du = 2 k / N by an N-point inverse FFT
        spec = np.abs(np.fft.ifft(weights, self._TABLE_SIZE) * self._TABLE_SIZE) ** 2
        self.table = spec / (np.abs(weights.sum()) ** 2)
        self.peak = float(self.table.max())

    def __call__(self, du: np.ndarray) -> np.ndarray:
        """Response at ``du = u_bin - u_target`` (any shape)."""
        pos = np.mod(np.asarray(du, dtype=np.float64), 2.0) * (self._TABLE_SIZE / 2.0)
        i0 = np.floor(pos).astype(np.int64) % self._TABLE_SIZE
        frac = pos - np.floor(pos)
        i1 = (i0 + 1) % self._TABLE_SIZE
        return self.table[i0] * (1 - frac) + self.table[i1] * frac

    def matrix(self, u_bins: np.ndarray, u_targets: np.ndarray) -> np.ndarray:
        """``M[b, j] = response(u_bins[b] - u_targets[j])``."""
        return self(np.asarray(u_bins)[:, None] - np.asarray(u_targets)[None, :])
