"""Render an ARS548-like radar point cloud from a scene frame.

A point-cloud radar runs its own detection (CFAR, angle estimation) inside the
sensor and outputs a few hundred points a frame (Dual-Radar's ARS548: 243-800,
mean 523). This renderer reproduces what a detector downstream sees:

- **object detections**: a Poisson number per road user (mean grows with
  sqrt(RCS) and falls with range), drawn from its visible scatterers by RCS,
  with Gaussian errors in range, azimuth and elevation; ``v_r`` is the
  ego-compensated radial velocity (velocity over ground projected on the line
  of sight, wheels with micro-Doppler), ``rcs`` in dBsm with scatter;
- **static clutter**: guard rails, buildings and poles, detected with a fixed
  probability, v_r ~ 0;
- **multipath ghosts**: occasional mirror images of road users (ground, rails);
- **false alarms**: uniform in the field of view with random v_r and low RCS.

Weather lowers detection rates and raises false alarms (:class:`WeatherModel`).
Columns: x, y, z, rcs, v_r (:mod:`edgeradar.data.points`).
"""

from __future__ import annotations

import numpy as np

from .config import PointSensorModel, WeatherModel
from .scatterers import ScattererSet, object_scatterers, occlusion_gain
from .scene import SceneFrame


def _polar_noise(xyz: np.ndarray, model: PointSensorModel, rng: np.random.Generator) -> np.ndarray:
    r = np.linalg.norm(xyz, axis=1)
    az = np.arctan2(xyz[:, 1], xyz[:, 0])
    el = np.arcsin(np.clip(xyz[:, 2] / np.maximum(r, 1e-6), -1, 1))
    r = r + rng.normal(0, model.range_sigma_m, r.size)
    az = az + np.deg2rad(rng.normal(0, model.azimuth_sigma_deg, r.size))
    el = el + np.deg2rad(rng.normal(0, model.elevation_sigma_deg, r.size))
    return np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], 1)


def _in_fov(xyz: np.ndarray, model: PointSensorModel) -> np.ndarray:
    r = np.linalg.norm(xyz, axis=1)
    az = np.degrees(np.arctan2(xyz[:, 1], xyz[:, 0]))
    el = np.degrees(np.arcsin(np.clip(xyz[:, 2] / np.maximum(r, 1e-6), -1, 1)))
    return (r > 0.5) & (r < model.max_range_m) & (np.abs(az) < model.azimuth_fov_deg) & (np.abs(el) < model.elevation_fov_deg)


def _radial(xyz: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    u = xyz / np.maximum(np.linalg.norm(xyz, axis=1, keepdims=True), 1e-6)
    return np.einsum("ij,ij->i", velocity, u)


def render_points(frame: SceneFrame, model: PointSensorModel, weather: WeatherModel,
                  rng: np.random.Generator) -> np.ndarray:
    """One frame's point cloud, ``(N, 5)`` float32: x, y, z, rcs (dBsm), v_r (compensated, m/s)."""
    rows = []
    sc = object_scatterers(frame, rng, ghosts=True)
    if len(sc):
        gain = occlusion_gain(sc.xyz, frame, exclude_owner=sc.owner)
        real = ~sc.ghost
        for owner in np.unique(sc.owner[real]):
            sel = np.nonzero(real & (sc.owner == owner))[0]
            vis = sc.rcs_m2[sel] * gain[sel]
            total = vis.sum()
            if total <= 0:
                continue
            r = float(np.linalg.norm(sc.xyz[sel].mean(0)))
            lam = (model.detections_at_10m * np.sqrt(total / 10.0) * (10.0 / max(r, 1.0)) ** model.detection_range_exponent
                   * weather.detection_factor * 10 ** (-2 * weather.attenuation_db_per_km * r / 1000 / 10))
            n = int(rng.poisson(lam))
            if n == 0:
                continue
            pick = rng.choice(sel, size=n, p=vis / total)
            rows.append(_detections(sc, pick, model, rng))
        ghosts = np.nonzero(sc.ghost)[0]
        if ghosts.size:
            for owner in np.unique(sc.owner[ghosts]):
                if rng.uniform() < model.ghost_probability:
                    cand = ghosts[sc.owner[ghosts] == owner]
                    rows.append(_detections(sc, rng.choice(cand, size=int(rng.integers(1, 3))), model, rng))
    if len(frame.static_xyz):
        r = np.linalg.norm(frame.static_xyz, axis=1)
        p = model.static_detection_probability * np.clip((20.0 / np.maximum(r, 1.0)) ** 0.5, 0, 1.5)
        p = p * occlusion_gain(frame.static_xyz, frame) ** 0.25 * weather.detection_factor
        hit = rng.uniform(size=r.size) < p
        if hit.any():
            xyz = _polar_noise(frame.static_xyz[hit], model, rng)
            rcs = 10 * np.log10(frame.static_rcs_m2[hit]) + rng.normal(0, model.rcs_sigma_db, int(hit.sum()))
            vr = rng.normal(0, model.velocity_sigma_mps, int(hit.sum()))
            rows.append(np.column_stack([xyz, rcs, vr]))
    n_fa = int(rng.poisson(model.false_alarms_per_frame * weather.false_alarm_factor))
    if n_fa:
        r = rng.uniform(2.0, model.max_range_m, n_fa)
        az = np.deg2rad(rng.uniform(-model.azimuth_fov_deg, model.azimuth_fov_deg, n_fa))
        el = np.deg2rad(rng.uniform(-model.elevation_fov_deg, model.elevation_fov_deg, n_fa) * 0.5)
        xyz = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], 1)
        rows.append(np.column_stack([xyz, rng.uniform(-15, 0, n_fa), rng.normal(0, 1.5, n_fa)]))
    if not rows:
        return np.zeros((0, 5), dtype=np.float32)
    pts = np.concatenate(rows)
    pts = pts[_in_fov(pts[:, :3], model)]
    return np.ascontiguousarray(pts, dtype=np.float32)


def _detections(sc: ScattererSet, pick: np.ndarray, model: PointSensorModel, rng: np.random.Generator) -> np.ndarray:
    xyz = _polar_noise(sc.xyz[pick], model, rng)
    vr = _radial(sc.xyz[pick], sc.velocity[pick]) + rng.normal(0, model.velocity_sigma_mps, pick.size)
    rcs = 10 * np.log10(np.maximum(sc.rcs_m2[pick], 1e-4)) + rng.normal(0, model.rcs_sigma_db, pick.size)
    return np.column_stack([xyz, rcs, vr])
