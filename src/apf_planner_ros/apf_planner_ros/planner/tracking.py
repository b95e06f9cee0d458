"""Tracking kernels of the world model: a constant-velocity filter, assignment, merging.

Pure numpy, no ROS, each piece testable alone:

* :class:`MotionWindow` — whether an object moves at all: a least-squares line through its
  positions of the last second, significant against the position noise.
* :class:`CvTrack` — one object's planar constant-velocity Kalman filter. State ``x, y, vx, vy``
  in odom; the measurement is a position; the process noise is white acceleration of spectral
  density ``q = σ_a²``. With isotropic measurement noise both axes share one 2 × 2 covariance
  ``[[Ppp, Ppv], [Ppv, Pvv]]`` (position, velocity), so predict and update are a few scalar
  operations. An innovation far outside its covariance (a maneuver: an obstacle that starts,
  stops or turns) inflates the covariance first, so the filter follows within a few frames.
* :func:`min_cost_assignment` — global nearest neighbour: the one-to-one assignment of
  detections to tracks with the least total squared distance among those that assign the most
  detections (rectangular Hungarian algorithm). :func:`associate` applies it per connected
  component of the gate graph (the pairs within each track's gate), and falls back to greedy
  nearest-first in components too large for it, so the cost stays bounded.
* :func:`merge_circles` — a conservative bound on the number of obstacles: circles on a grid
  are replaced by one circle per cell that contains every circle of the cell; the cell grows
  until at most ``max_n`` circles remain (a hedge of 1000 blobs becomes a few dozen).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

# χ² (2 degrees of freedom) at 99 %: a position innovation beyond this many "sigmas squared"
# is a maneuver, not noise.
CHI2_2DOF_99 = 9.21
# Largest component solved exactly (rows or columns); larger ones go greedy.
MAX_EXACT = 12
# Cost of leaving a detection unassigned when a gated track is free: above any gated cost, so
# every detection that can take a track does (cardinality first), then the least distance.
_UNASSIGNED = 1e6
_FORBIDDEN = 1e12


class CvTrack:
    """Constant-velocity Kalman filter of one object (positions [m], velocities [m/s]).

    Args:
        x, y: first measured position [m].
        t: its time [s].
        r: measurement variance of that position [m²].
        speed_sigma_mps: prior standard deviation of the (unknown) velocity [m/s].
    """

    __slots__ = ('ppp', 'ppv', 'pvv', 't', 'vx', 'vy', 'x', 'y')

    def __init__(self, x: float, y: float, t: float, r: float, speed_sigma_mps: float) -> None:
        self.x, self.y, self.vx, self.vy, self.t = x, y, 0.0, 0.0, t
        self.ppp, self.ppv, self.pvv = r, 0.0, speed_sigma_mps ** 2

    def predicted(self, t: float, coast_s: float = math.inf) -> tuple[float, float, float]:
        """Position and its variance at ``t``, not changing the state.

        ``t`` before the state's time gives the state's position; at most ``coast_s`` of
        extrapolation.
        """
        dt = min(max(t - self.t, 0.0), coast_s)
        return (self.x + self.vx * dt, self.y + self.vy * dt,
                self.ppp + 2.0 * dt * self.ppv + dt * dt * self.pvv)

    def predict(self, t: float, q: float) -> None:
        """Advance the state to ``t`` (no-op for ``t`` at or before the state's time)."""
        dt = t - self.t
        if dt <= 0.0:
            return
        self.x += self.vx * dt
        self.y += self.vy * dt
        self.ppp += 2.0 * dt * self.ppv + dt * dt * self.pvv + q * dt ** 3 / 3.0
        self.ppv += dt * self.pvv + q * dt * dt / 2.0
        self.pvv += q * dt
        self.t = t

    def update(self, zx: float, zy: float, r: float, max_speed_mps: float) -> float:
        """Fuse a position measured at the state's time; returns its normalised innovation².

        A maneuver (innovation beyond the 99 % ellipse) inflates the covariance by the excess
        before the update, so the velocity follows a change within a few frames; the speed is
        clamped to ``max_speed_mps``.
        """
        ix, iy = zx - self.x, zy - self.y
        s = self.ppp + r
        nis = (ix * ix + iy * iy) / s
        if nis > CHI2_2DOF_99:
            k = min(nis / CHI2_2DOF_99, 100.0)
            self.ppp, self.ppv, self.pvv = k * self.ppp, k * self.ppv, k * self.pvv
            s = self.ppp + r
        k0, k1 = self.ppp / s, self.ppv / s
        self.x += k0 * ix
        self.y += k0 * iy
        self.vx += k1 * ix
        self.vy += k1 * iy
        self.ppp, self.ppv, self.pvv = ((1.0 - k0) * self.ppp, (1.0 - k0) * self.ppv,
                                        self.pvv - k1 * self.ppv)
        speed = math.hypot(self.vx, self.vy)
        if speed > max_speed_mps:
            self.vx *= max_speed_mps / speed
            self.vy *= max_speed_mps / speed
        return nis


# Default standard deviations of the fitted speed at which a static track becomes moving
# (parameter track_moving_enter_sd). The speed of a static object's fit is Rayleigh-distributed:
# P(> k sd) = exp(-k²/2): 1.1 % per update at 3, 0.22 % at 3.5, 4e-5 at 4.5. Measured in the
# closed loop (static paper worlds, 2 cm noise, 16 runs, 3245 updates): 1.2 % above 3 sd, 0.28 %
# above 3.5, none above 4 — but a few hundred updates per mission made 3.5 a false "moving" in
# one mission of two, which turned on caution (unseen tracks grow) and "yielding", and ended
# static missions TRAPPED.
ENTER_SD = 4.5


class MotionWindow:
    """Least-squares velocity over the last ``window_s`` of measured positions: the motion test.

    The Kalman velocity reacts within a frame or two but is noisy (its process noise must allow
    maneuvers); whether an object *moves at all* is decided on the straight-line fit of its
    recent positions instead, whose slope has a standard deviation ``σ / sqrt(Σ (t − t̄)²)``
    (0.02 m noise, 15 frames over 1 s: 0.018 m/s), so 0.1 m/s is told from noise.
    """

    __slots__ = ('_t', '_x', '_y', 'moving', 'moving_since', 'window_s')

    def __init__(self, window_s: float = 1.0) -> None:
        self.window_s = window_s
        self._t: list[float] = []
        self._x: list[float] = []
        self._y: list[float] = []
        self.moving = False
        self.moving_since = math.inf  # time of the last position when it became moving [s]

    def add(self, t: float, x: float, y: float) -> None:
        """Record one measured position (older than the window: dropped)."""
        self._t.append(t)
        self._x.append(x)
        self._y.append(y)
        cut = 0
        while cut < len(self._t) - 2 and self._t[cut] < t - self.window_s:
            cut += 1
        if cut:
            del self._t[:cut], self._x[:cut], self._y[:cut]

    def last(self) -> tuple[float, float, float] | None:
        """The newest recorded position as (t, x, y), or None when empty."""
        return (self._t[-1], self._x[-1], self._y[-1]) if self._t else None

    def restart(self) -> None:
        """Drop the recorded positions (the motion evidence starts again; ``moving`` stays)."""
        self._t.clear()
        self._x.clear()
        self._y.clear()

    def velocity(self, sigma_m: float) -> tuple[float, float, float]:
        """Fitted velocity (vx, vy) [m/s] and its standard deviation per axis [m/s].

        ``sigma_m`` is the position noise assumed (the larger of it and the fit's residual RMS
        is used). Fewer than 4 positions, or less than a quarter window: infinite deviation.
        """
        n = len(self._t)
        if n < 4 or self._t[-1] - self._t[0] < 0.25 * self.window_s:
            return 0.0, 0.0, math.inf
        # Plain sums: a dozen points, faster than numpy's per-call overhead.
        tm, xm, ym = sum(self._t) / n, sum(self._x) / n, sum(self._y) / n
        t = [v - tm for v in self._t]
        stt = sum(v * v for v in t)
        if stt <= 0.0:
            return 0.0, 0.0, math.inf
        x = [v - xm for v in self._x]
        y = [v - ym for v in self._y]
        vx = sum(a * b for a, b in zip(t, x, strict=True)) / stt
        vy = sum(a * b for a, b in zip(t, y, strict=True)) / stt
        res = sum((a - vx * c) ** 2 + (b - vy * c) ** 2 for a, b, c in zip(x, y, t, strict=True))
        rms = math.sqrt(res / max(2 * n - 4, 1))
        return vx, vy, max(rms, sigma_m) / math.sqrt(stt)

    def classify(self, moving_speed_mps: float, sigma_m: float,
                 enter_sd: float = ENTER_SD) -> bool:
        """Update and return :attr:`moving`: the fitted speed is both fast and significant.

        Becomes moving when the fitted speed exceeds ``moving_speed_mps`` and ``enter_sd``
        standard deviations; stays moving until it falls below half that speed or 2 standard
        deviations (hysteresis, so a slow object does not flicker). Too few positions to fit
        (infinite deviation) is no evidence either way: the flag stays. A mover seen again
        after 1.5 s out of view had three positions in its window, was called static on that
        frame, and the robot, which had been yielding to it, latched TRAPPED at once
        (launched ``crossing``).
        """
        vx, vy, sd = self.velocity(sigma_m)
        speed = math.hypot(vx, vy)
        if self.moving:
            if not math.isfinite(sd):
                return True
            self.moving = speed >= 0.5 * moving_speed_mps and speed >= 2.0 * sd
        else:
            self.moving = speed > moving_speed_mps and speed > enter_sd * sd
            if self.moving:
                self.moving_since = self._t[-1]
        if not self.moving:
            self.moving_since = math.inf
        return self.moving


# ---------------------------------------------------------------------- assignment
def min_cost_assignment(cost: npt.NDArray[np.float64]) -> list[tuple[int, int]]:
    """Rows to columns, one-to-one, minimising the total cost (Hungarian, O(n²·m)).

    Entries ≥ 1e12 are forbidden pairs. Every row is assigned a column when the matrix has at
    least as many columns as rows (pad otherwise); forbidden pairs are dropped from the result.
    """
    n, m = cost.shape
    if n == 0 or m == 0:
        return []
    if n > m:
        return [(i, j) for j, i in min_cost_assignment(cost.T.copy())]
    # Jonker-style shortest augmenting paths with potentials; index 0 is a sentinel column.
    u = np.zeros(n + 1)
    v = np.zeros(m + 1)
    owner = np.zeros(m + 1, dtype=np.int64)     # row (1-based) assigned to each column
    way = np.zeros(m + 1, dtype=np.int64)
    for i in range(1, n + 1):
        owner[0] = i
        j0 = 0
        minv = np.full(m + 1, np.inf)
        used = np.zeros(m + 1, dtype=bool)
        while True:
            used[j0] = True
            i0 = owner[j0]
            cur = cost[i0 - 1] - u[i0] - v[1:]
            free = ~used[1:]
            better = free & (cur < minv[1:])
            minv[1:][better] = cur[better]
            way[1:][better] = j0
            cand = np.where(free, minv[1:], np.inf)
            j1 = int(np.argmin(cand)) + 1
            delta = float(cand[j1 - 1])
            idx = np.nonzero(used)[0]
            u[owner[idx]] += delta
            v[idx] -= delta
            minv[1:][free] -= delta
            j0 = j1
            if owner[j0] == 0:
                break
        while j0:
            j1 = int(way[j0])
            owner[j0] = owner[j1]
            j0 = j1
    return [(int(owner[j]) - 1, j - 1) for j in range(1, m + 1)
            if owner[j] and cost[owner[j] - 1, j - 1] < _FORBIDDEN]


def _components(pairs: Sequence[tuple[int, int]], n: int) -> list[list[tuple[int, int]]]:
    """Connected components of the bipartite gate graph (detections 0..n-1, tracks n..)."""
    parent: dict[int, int] = {}

    def find(a: int) -> int:
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in pairs:
        ra, rb = find(i), find(n + j)
        if ra != rb:
            parent[ra] = rb
    groups: dict[int, list[tuple[int, int]]] = {}
    for i, j in pairs:
        groups.setdefault(find(i), []).append((i, j))
    return list(groups.values())


def associate(dist: npt.NDArray[np.float64], gate: npt.NDArray[np.bool_]
              ) -> list[tuple[int, int]]:
    """Global nearest neighbour: (detection, track) pairs, each index at most once.

    Args:
        dist: (N detections, M tracks) distances [m] to the tracks' predicted positions.
        gate: which pairs may be associated (inside the track's gate, velocity-consistent).

    Returns:
        The assignment that associates the most detections with the least total squared
        distance, solved exactly in every component of the gate graph up to
        :data:`MAX_EXACT` rows or columns, nearest-first beyond (bounded cost).
    """
    ii, jj = np.nonzero(gate)
    pairs = list(zip(ii.tolist(), jj.tolist(), strict=True))
    out: list[tuple[int, int]] = []
    for comp in _components(pairs, dist.shape[0]):
        rows = sorted({i for i, _ in comp})
        cols = sorted({j for _, j in comp})
        if len(comp) == 1:
            out.append(comp[0])
            continue
        if len(rows) > MAX_EXACT or len(cols) > MAX_EXACT:
            out.extend(_greedy(comp, dist))
            continue
        sub = np.full((len(rows), len(cols) + len(rows)), _FORBIDDEN)
        ri = {r: k for k, r in enumerate(rows)}
        ci = {c: k for k, c in enumerate(cols)}
        for i, j in comp:
            sub[ri[i], ci[j]] = dist[i, j] ** 2
        sub[np.arange(len(rows)), len(cols) + np.arange(len(rows))] = _UNASSIGNED
        for a, b in min_cost_assignment(sub):
            if b < len(cols):
                out.append((rows[a], cols[b]))
    return out


def _greedy(pairs: Sequence[tuple[int, int]], dist: npt.NDArray[np.float64]
            ) -> list[tuple[int, int]]:
    """Nearest first, each detection and track at most once."""
    order = sorted(pairs, key=lambda p: float(dist[p]))
    used_d: set[int] = set()
    used_t: set[int] = set()
    out = []
    for i, j in order:
        if i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
            out.append((i, j))
    return out


# ---------------------------------------------------------------------- merging
def merge_circles(xy: npt.NDArray[np.float64], radius: npt.NDArray[np.float64], max_n: int,
                  cell_m: float = 0.1) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                                                float]:
    """At most ``max_n`` circles that together contain every input circle.

    Circles are grouped by the grid cell of their centre (cell ``cell_m``, ×1.5 until at most
    ``max_n`` cells are occupied); each group becomes the circle around the group's centroid that
    contains all its members. Conservative: no point covered by an input circle is uncovered.

    Returns:
        Centres (K, 2), radii (K,) and the cell size used [m] (0 when nothing was merged).
    """
    if len(xy) <= max_n:
        return xy, radius, 0.0
    cell = cell_m
    while True:
        keys = np.floor(xy / cell).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        if len(counts) <= max_n:
            break
        cell *= 1.5
    k = len(counts)
    centre = np.zeros((k, 2))
    np.add.at(centre, inverse, xy)
    centre /= counts[:, None]
    reach = np.hypot(*(xy - centre[inverse]).T) + radius
    out_r = np.zeros(k)
    np.maximum.at(out_r, inverse, reach)
    return centre, out_r, cell
