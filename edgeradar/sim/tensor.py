"""Render a 4D radar tensor (Doppler, Range, Azimuth, Elevation) from a scene frame.

The tensor is the sum of independently rendered parts, each a named, documented
piece of physics (``docs/simulator.md``):

1. **noise**: exponentially distributed power per cell (complex Gaussian
   receiver noise), mean shaped by the IF high-pass filter, plus an ADC floor;
   weather raises it;
2. **leakage**: TX-to-RX coupling in the first range bins at zero Doppler
   (K-Radar's near-range FFT artefact);
3. **static world**: guard rails, buildings, poles (discrete scatterers) and
   the road surface (distributed, constant-gamma clutter), spread by the
   range / azimuth / elevation responses; their Doppler is the ego-motion
   Doppler ``-v_ego . u`` of the cell direction ``u`` (a yaw rate adds nothing
   radially for a sensor at the rotation centre), wrapped into K-Radar's
   +-1.93 m/s span;
4. **weather volume clutter**: rain / snow backscatter in every cell, r^-2;
5. **road users** and their **multipath ghosts**: every scatterer rendered
   exactly as the outer product of its four axis responses (Doppler from its
   radial velocity relative to the sensor, wrapped); power by the radar
   equation with the IF filter, element gain, two-way weather attenuation,
   radome loss, occlusion and Swerling-I fluctuation.

Parts add in power (incoherently): interference between scatterers is not
modelled; each discrete scatterer's power fluctuates from frame to frame, and
distributed clutter carries per-cell speckle.

Cost is dominated by the noise draw and one pass per Doppler bin over the
(R, A, E) grid; road users are blocks of matrix products over the few range
bins they occupy (``edgeradar bench sim`` times it).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..data.axes import RadarAxes
from .config import RadarModel, WeatherModel
from .psf import AngleResponse, BinResponse
from .scatterers import object_scatterers, occlusion_gain
from .scene import SceneFrame

RANGE_HALF_SUPPORT_BINS = 10  # Hann range response 10 bins out is ~ -67 dB: below the noise of any return
GROUP_SPAN_BINS = 24  # road users within this many range bins share one block of matrix products
ROAD_GAMMA_DB = {"asphalt": -22.0, "terrain": -14.0}  # constant-gamma clutter model, sigma0 = gamma sin(psi)


@dataclasses.dataclass
class RenderStats:
    """Total power (sum over all cells, linear) of each rendered part."""

    parts: dict[str, float]

    def shares(self) -> dict[str, float]:
        total = sum(self.parts.values())
        return {k: (v / total if total > 0 else 0.0) for k, v in self.parts.items()}


class TensorRenderer:
    """Renders DRAE tensors on fixed bin axes with a fixed radar model."""

    def __init__(self, axes: RadarAxes, radar: RadarModel = RadarModel()):
        self.axes, self.radar = axes, radar
        d, r, a, e = axes.shape
        self.shape = (d, r, a, e)
        self.range_resp = BinResponse(radar.range_response, r, circular=False)
        self.doppler_resp = BinResponse(radar.doppler_response, d, circular=True)
        cal = np.random.default_rng(radar.calibration_seed)
        self.az_resp = AngleResponse(radar.azimuth_response, cal)
        self.el_resp = AngleResponse(radar.elevation_response, cal)
        # bin directions: K-Radar stores angles negated (axes.py)
        self.az_true = np.deg2rad(-axes.azimuth_deg)
        self.el_true = np.deg2rad(-axes.elevation_deg)
        self.u_az, self.u_el = np.sin(self.az_true), np.sin(self.el_true)
        self.range_m = axes.range_m
        self.range_step = float(np.mean(np.diff(axes.range_m)))
        self._range_matrix = self.range_resp.matrix(np.arange(r)).astype(np.float32)
        self._az_matrix = self.az_resp.matrix(self.u_az, self.u_az).astype(np.float32)
        self._el_matrix = self.el_resp.matrix(self.u_el, self.u_el).astype(np.float32)
        cel = np.cos(self.el_true)
        self.cell_dirs = np.stack(np.broadcast_arrays(
            cel[None, :] * np.cos(self.az_true)[:, None], cel[None, :] * np.sin(self.az_true)[:, None],
            np.sin(self.el_true)[None, :]), axis=-1)  # (A, E, 3)

    # ------------------------------------------------------------------ power law

    def if_gain(self, r: np.ndarray) -> np.ndarray:
        """IF high-pass power response, -> 1 far beyond the cutoff."""
        n = self.radar.if_highpass_order
        if n == 0:
            return np.ones_like(np.asarray(r, dtype=np.float64))
        x = (np.asarray(r, dtype=np.float64) / self.radar.if_highpass_cutoff_m) ** (2 * n)
        return x / (1 + x)

    def path_gain(self, r: np.ndarray, weather: WeatherModel, exponent: float | None = None) -> np.ndarray:
        """Power of a 1 m^2 scatterer at range ``r`` on boresight (no fluctuation)."""
        n = self.radar.range_exponent if exponent is None else exponent
        r = np.maximum(np.asarray(r, dtype=np.float64), 0.05)
        g = 10 ** (self.radar.point_target_db_at_10m / 10) * (r / 10.0) ** (-n) * self.if_gain(r) / self.if_gain(10.0)
        loss_db = 2 * weather.attenuation_db_per_km * r / 1000 + weather.radome_loss_db
        return g * 10 ** (-loss_db / 10)

    def element_gain(self, az: np.ndarray, el: np.ndarray) -> np.ndarray:
        q = self.radar.element_gain_exponent
        return (np.clip(np.cos(az), 0, None) * np.clip(np.cos(el), 0, None)) ** q

    # ------------------------------------------------------------------ fractional indices

    def _frac_index(self, axis: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Fractional bin index of ``values`` on an increasing axis, extrapolated linearly."""
        step = (axis[-1] - axis[0]) / (axis.size - 1)
        idx = np.interp(values, axis, np.arange(axis.size, dtype=np.float64))
        below, above = values < axis[0], values > axis[-1]
        idx = np.where(below, (values - axis[0]) / step, idx)
        return np.where(above, axis.size - 1 + (values - axis[-1]) / step, idx)

    def doppler_index(self, v_r: np.ndarray) -> np.ndarray:
        """Fractional Doppler bin of radial velocity ``v_r`` (m/s, + receding), wrapped into the span."""
        dop = self.axes.doppler_mps
        step = self.axes.doppler_step_mps
        return np.mod((np.asarray(v_r) - dop[0]) / step, dop.size)

    # ------------------------------------------------------------------ render

    def render(self, frame: SceneFrame, weather: WeatherModel, rng: np.random.Generator) -> tuple[np.ndarray, RenderStats]:
        """Render one frame; returns the DRAE float32 tensor and the power of each part."""
        d, r, a, e = self.shape
        parts: dict[str, float] = {}
        tensor = self._noise(weather, rng, parts)
        self._leakage(tensor, parts)
        discrete, distributed, weather_map = self._static_maps(frame, weather, rng)
        speckle = rng.standard_exponential(size=(r, a, e), dtype=np.float32)  # per-cell, distributed clutter
        self._add_static(tensor, frame, discrete, distributed, weather_map, speckle, parts)
        self._add_objects(tensor, frame, weather, rng, parts)
        return tensor, RenderStats(parts)

    def _noise(self, weather: WeatherModel, rng: np.random.Generator, parts: dict) -> np.ndarray:
        d, r, a, e = self.shape
        radar = self.radar
        mean = (10 ** ((radar.noise_floor_db + weather.noise_rise_db) / 10) * self.if_gain(self.range_m)
                + 10 ** (radar.adc_floor_db / 10)).astype(np.float32)
        tensor = np.empty(self.shape, dtype=np.float32)
        rng.standard_exponential(out=tensor, dtype=np.float32)
        tensor *= mean[None, :, None, None]
        parts["noise"] = float(mean.sum() * d * a * e)  # expected total: exact enough for a share
        return tensor

    def _leakage(self, tensor: np.ndarray, parts: dict) -> None:
        radar = self.radar
        n = min(radar.leakage_bins, self.shape[1])
        if n == 0:
            parts["leakage"] = 0.0
            return
        level = 10 ** ((radar.leakage_db - radar.leakage_decay_db_per_bin * np.arange(n)) / 10)
        angular = (self.az_resp(self.u_az)[:, None] * self.el_resp(self.u_el)[None, :] + 1e-3)
        doppler = self.doppler_resp(np.arange(self.shape[0]) - self.doppler_index(0.0))
        block = (doppler[:, None, None, None] * level[None, :, None, None] * angular[None, None]).astype(np.float32)
        tensor[:, :n] += block
        parts["leakage"] = float(block.sum())

    def _static_maps(self, frame: SceneFrame, weather: WeatherModel, rng: np.random.Generator):
        """Mean power of the static world on the (R, A, E) grid, before the Doppler axis.

        Returns ``(discrete, distributed, weather)``: discrete scatterers (already
        fluctuated) spread by the responses; the road's distributed clutter; the
        weather's volume clutter (or ``None``). Per-cell speckle of the last two is
        applied in :meth:`_add_static`.
        """
        d, r, a, e = self.shape
        xyz, rcs = frame.static_xyz, frame.static_rcs_m2
        discrete = np.zeros((r, a, e), dtype=np.float32)
        if len(xyz):
            rr = np.linalg.norm(xyz, axis=1)
            az = np.arctan2(xyz[:, 1], xyz[:, 0])
            el = np.arcsin(np.clip(xyz[:, 2] / np.maximum(rr, 1e-6), -1, 1))
            power = rcs * self.path_gain(rr, weather) * self.element_gain(az, el) * occlusion_gain(xyz, frame)
            if self.radar.swerling_fluctuation:
                power = power * rng.standard_exponential(len(power))
            self._splat(discrete, rr, az, el, power)
        discrete = self._spread(discrete)
        # road surface: one ground point per (range, azimuth) cell
        h = frame.sensor_height_m
        rg = self.range_m
        valid = rg > h + 0.5
        rho = np.sqrt(np.maximum(rg ** 2 - h ** 2, 0))
        gx = rho[:, None] * np.cos(self.az_true)[None, :]
        gy = rho[:, None] * np.sin(self.az_true)[None, :]
        on_road = np.abs(gy - frame.road_center_y_m) < frame.road_half_width_m
        gamma = np.where(on_road, 10 ** (ROAD_GAMMA_DB["asphalt"] / 10), 10 ** (ROAD_GAMMA_DB["terrain"] / 10))
        psi = np.arcsin(np.clip(h / np.maximum(rg, 1e-6), 0, 1))[:, None]
        daz = abs(float(np.mean(np.diff(self.az_true))))
        area = rho[:, None] * self.range_step * daz
        el_g = -psi * np.ones_like(gx)
        rr_g = np.broadcast_to(rg[:, None], gx.shape)
        road = (gamma * np.sin(psi) * area * self.path_gain(rr_g, weather)
                * self.element_gain(np.broadcast_to(self.az_true[None, :], gx.shape), el_g))
        ground_xyz = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, -h)], 1)
        road = road * occlusion_gain(ground_xyz, frame).reshape(gx.shape)
        road[~valid] = 0
        distributed = np.zeros((r, a, e), dtype=np.float32)
        self._splat(distributed, rr_g.ravel(), np.broadcast_to(self.az_true[None, :], gx.shape).ravel(),
                    el_g.ravel(), road.ravel())
        distributed = self._spread(distributed)
        weather_map = None
        if weather.volume_clutter_db_at_10m is not None:
            rv = np.maximum(rg, 0.5)
            vol = (10 ** (weather.volume_clutter_db_at_10m / 10) * (rv / 10.0) ** -2 * self.if_gain(rv)
                   / self.if_gain(10.0) * 10 ** (-(2 * weather.attenuation_db_per_km * rv / 1000) / 10))
            egain = self.element_gain(self.az_true[:, None], self.el_true[None, :])
            weather_map = (vol[:, None, None] * egain[None]).astype(np.float32)
        return discrete, distributed, weather_map

    def _splat(self, grid: np.ndarray, rr, az, el, power) -> None:
        """Add ``power`` at fractional (range, azimuth, elevation) positions, trilinearly."""
        ri = self._frac_index(self.range_m, rr)
        ai = self._frac_index(self.axes.azimuth_deg, -np.rad2deg(az))
        ei = self._frac_index(self.axes.elevation_deg, -np.rad2deg(el))
        r_n, a_n, e_n = grid.shape
        keep = (ri >= 0) & (ri <= r_n - 1) & (ai >= 0) & (ai <= a_n - 1) & (ei >= 0) & (ei <= e_n - 1) & (power > 0)
        ri, ai, ei, power = ri[keep], ai[keep], ei[keep], power[keep]
        r0, a0, e0 = (np.minimum(np.floor(v).astype(int), n - 2) for v, n in ((ri, r_n), (ai, a_n), (ei, e_n)))
        fr, fa, fe = ri - r0, ai - a0, ei - e0
        for dr, wr in ((0, 1 - fr), (1, fr)):
            for da, wa in ((0, 1 - fa), (1, fa)):
                for de, we in ((0, 1 - fe), (1, fe)):
                    np.add.at(grid, (r0 + dr, a0 + da, e0 + de), (power * wr * wa * we).astype(np.float32))

    def _spread(self, grid: np.ndarray) -> np.ndarray:
        """Apply the range, azimuth and elevation responses to a map of bin-centred power."""
        out = np.tensordot(self._range_matrix, grid, axes=(1, 0))            # (R, A, E)
        out = np.einsum("ij,rje->rie", self._az_matrix, out, optimize=True)
        out = np.einsum("ij,raj->rai", self._el_matrix, out, optimize=True)
        return np.ascontiguousarray(out, dtype=np.float32)

    def _add_static(self, tensor, frame: SceneFrame, discrete, distributed, weather_map, speckle, parts) -> None:
        d, r, a, e = self.shape
        v_static = -(self.cell_dirs @ frame.ego_velocity)  # (A, E): world at rest, seen from the ego
        didx = self.doppler_index(v_static)
        dop = self.doppler_resp(np.arange(d)[:, None, None] - didx[None]).astype(np.float32)  # (D, A, E)
        speckle_mean = distributed if weather_map is None else distributed + weather_map
        static = discrete + speckle_mean * speckle
        tmp = np.empty((r, a, e), dtype=np.float32)
        for k in range(d):
            np.multiply(static, dop[k][None], out=tmp)
            tensor[k] += tmp
        dsum = dop.sum(axis=0)  # (A, E)
        parts["static clutter"] = float(((discrete + distributed * speckle).sum(axis=0) * dsum).sum())
        if weather_map is not None:
            parts["weather clutter"] = float(((weather_map * speckle).sum(axis=0) * dsum).sum())
        else:
            parts["weather clutter"] = 0.0

    def _add_objects(self, tensor, frame: SceneFrame, weather: WeatherModel, rng, parts) -> None:
        d, r, a, e = self.shape
        sc = object_scatterers(frame, rng)
        parts["objects"] = parts["other road users"] = parts["multipath ghosts"] = 0.0
        if len(sc) == 0:
            return
        rr = np.linalg.norm(sc.xyz, axis=1)
        az = np.arctan2(sc.xyz[:, 1], sc.xyz[:, 0])
        el = np.arcsin(np.clip(sc.xyz[:, 2] / np.maximum(rr, 1e-6), -1, 1))
        u = sc.xyz / np.maximum(rr, 1e-6)[:, None]
        v_rel = sc.velocity - frame.ego_velocity[None, :]
        v_r = np.einsum("ij,ij->i", v_rel, u)
        power = (sc.rcs_m2 * self.path_gain(rr, weather) * self.element_gain(az, el)
                 * occlusion_gain(sc.xyz, frame, exclude_owner=sc.owner))
        if self.radar.swerling_fluctuation:
            power = power * rng.standard_exponential(len(power))
        ridx = self._frac_index(self.range_m, rr)
        keep = (ridx > -RANGE_HALF_SUPPORT_BINS) & (ridx < r + RANGE_HALF_SUPPORT_BINS) & (power > 0)
        didx = self.doppler_index(v_r)
        kinds = np.array([frame.objects[o].kind for o in sc.owner])
        category = np.where(sc.ghost, "multipath ghosts", np.where(kinds == "sedan", "objects", "other road users"))
        order = np.argsort(ridx)
        order = order[keep[order]]
        if order.size == 0:
            return
        dbins = np.arange(d)
        for group in _range_groups(ridx[order], order):
            lo = max(0, int(np.floor(ridx[group].min())) - RANGE_HALF_SUPPORT_BINS)
            hi = min(r, int(np.ceil(ridx[group].max())) + RANGE_HALF_SUPPORT_BINS + 1)
            if hi <= lo:
                continue
            rb = np.arange(lo, hi)
            rm = self.range_resp(rb[None, :] - ridx[group][:, None])                       # (S, Rw)
            dm = self.doppler_resp(dbins[None, :] - didx[group][:, None])                   # (S, D)
            am = self.az_resp(self.u_az[None, :] - np.sin(az[group])[:, None])               # (S, A)
            em = self.el_resp(self.u_el[None, :] - np.sin(el[group])[:, None])               # (S, E)
            m1 = (power[group][:, None, None] * dm[:, :, None] * rm[:, None, :]).reshape(len(group), -1)
            m2 = (am[:, :, None] * em[:, None, :]).reshape(len(group), -1)
            block = (m1.astype(np.float32).T @ m2.astype(np.float32)).reshape(d, hi - lo, a, e)
            tensor[:, lo:hi] += block
            totals = power[group] * dm.sum(1) * rm.sum(1) * am.sum(1) * em.sum(1)
            for cat in np.unique(category[group]):
                parts[str(cat)] += float(totals[category[group] == cat].sum())


def _range_groups(sorted_ridx: np.ndarray, order: np.ndarray) -> list[np.ndarray]:
    """Split range-sorted scatterers into groups spanning at most ``GROUP_SPAN_BINS`` bins."""
    groups, start = [], 0
    for i in range(1, len(order) + 1):
        if i == len(order) or sorted_ridx[i] - sorted_ridx[start] > GROUP_SPAN_BINS:
            groups.append(order[start:i])
            start = i
    return groups
