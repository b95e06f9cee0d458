"""Figures of the simulator (matplotlib, Agg backend).

Paths like the paper's Figs. 4, 9, 10, 15 and repulsive field surfaces like Figs. 5–8.
Algorithms never import this module.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from .api import ApfParams, Method
from .forces import clearance_floor
from .scenario import Scenario
from .simulator import SimResult


def plot_paths(scenario: Scenario, results: Sequence[SimResult], out: str | Path) -> None:
    """Overlay the methods' paths with the obstacles and their influence circles.

    Args:
        scenario: the scene (start, goal, obstacles, ρ0).
        results: one result per method.
        out: PNG file to write.
    """
    fig, ax = plt.subplots(figsize=(7, 7))
    rr = scenario.params.robot_radius
    for x, y, r in scenario.obstacles:
        ax.add_patch(plt.Circle((x, y), r + rr + scenario.params.rho0, fill=False, ls=':',
                                color='tab:green', alpha=0.6))
        ax.add_patch(plt.Circle((x, y), max(r, 0.012 * scenario.params.rho0), color='g'))
        if rr > 0.0:
            ax.add_patch(plt.Circle((x, y), r + rr, fill=False, color='g', ls='--', alpha=0.6))
    for res in results:
        ax.plot(res.path[:, 0], res.path[:, 1], lw=1.5,
                label=f'{res.method}: {res.status.value}, L={res.path_length:.1f}')
    ax.plot(*scenario.start, 'ko', label='start')
    ax.plot(*scenario.goal, 'r*', ms=14, label='goal')
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='best')
    ax.set_title(scenario.name)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def repulsive_potential(method: Method, xs: np.ndarray, ys: np.ndarray, scenario: Scenario) \
        -> np.ndarray:
    """Repulsive potential (khatib, krogh, sfeir) or |repulsive force| (sun_gauss, sun, robust).

    The paper's Figs. 5–7 show potentials; Fig. 8 (its own method) is defined by a force only,
    so the magnitude of the modified force is drawn for the Sun models.
    """
    params: ApfParams = scenario.params
    gx, gy = scenario.goal
    d2 = (xs - gx) ** 2 + (ys - gy) ** 2
    k2 = params.kappa**2
    phi = np.zeros_like(xs)
    fx = np.zeros_like(xs)
    fy = np.zeros_like(xs)
    for ox, oy, r in scenario.obstacles:
        dist = np.maximum(np.hypot(xs - ox, ys - oy), 1e-12)
        rho = np.maximum(dist - r - params.robot_radius, clearance_floor(params) * 1e6)
        excess = np.maximum(1.0 / rho - 1.0 / params.rho0, 0.0)
        phi += 0.5 * params.eta * excess**2
        mag = params.eta * excess / rho**2
        fx += mag * (xs - ox) / dist
        fy += mag * (ys - oy) / dist
    if method is Method.KHATIB:
        return phi
    if method is Method.KROGH:
        return phi * d2
    if method is Method.SFEIR:
        return phi * (1.0 - np.exp(-d2 / k2))
    gauss = 1.0 - np.exp(-d2 / k2)
    if method is Method.SUN:   # eq. 9-10: world-frame components scaled
        return gauss * np.hypot((1.0 + params.alpha) * fx, (1.0 + params.beta) * fy)
    return gauss * np.hypot(fx, fy)


def plot_fields(scenario: Scenario, methods: Sequence[Method], out: str | Path,
                resolution: int = 120) -> None:
    """Draw the repulsive field surface of each method (clipped for display), one panel each."""
    obs = scenario.obstacles
    pts = np.vstack([scenario.start, scenario.goal] + ([obs[:, :2]] if len(obs) else []))
    lo, hi = pts.min(axis=0) - 5.0, pts.max(axis=0) + 5.0
    xs, ys = np.meshgrid(np.linspace(lo[0], hi[0], resolution),
                         np.linspace(lo[1], hi[1], resolution))
    cols = min(3, len(methods))
    rows = math.ceil(len(methods) / cols)
    fig = plt.figure(figsize=(5 * cols, 4.2 * rows))
    for i, method in enumerate(methods):
        z = repulsive_potential(method, xs, ys, scenario)
        positive = z[z > 0]
        cap = float(np.percentile(positive, 97)) if positive.size else 1.0
        ax = fig.add_subplot(rows, cols, i + 1, projection='3d')
        ax.plot_surface(xs, ys, np.minimum(z, cap), cmap='viridis', linewidth=0)
        kind = 'potential' if method in (Method.KHATIB, Method.KROGH, Method.SFEIR) else '|force|'
        ax.set_title(f'{method.value}: repulsive {kind} (clipped at {cap:.3g})', fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
