"""Schedules: where the light arm and the detector arm go, in order.

A schedule is an ordered list of nominal direction pairs (wi toward the light,
wo toward the detector, both in the sample's local frame, z = normal). Four
kinds, as a gonio-reflectometer campaign is planned:

- ``full4d(n)``: every pair of bin centres of gonio's n × n equal-projected-
  solid-angle grids (the `.gbtf` grids), so the result is a `tabulated` table;
- ``isotropic(n_theta_h, n_theta_d, n_phi_d)``: a tensor grid in Rusinkiewicz's
  (θh, θd, φd) (MERL's parameterization; θh square-root spaced as MERL's), φd in
  [0, π/2] by the symmetries of an isotropic BRDF (period π by reciprocity,
  f(φd) = f(−φd) by isotropy; where θh = 0 or θd = 0 only φd = 0 is measured);
  interpolated trilinearly onto MERL's grid;
- ``inplane(theta_i, theta_o)``: the classic in-plane scan (φo = π on the
  specular side, negative θo on the light's side);
- ``from_directions(wi, wo)`` / ``from_angles(...)``: a user's list.

``adaptive(...)`` (in `gonio.acquire.instrument`, because it measures a pilot scan
first) is an isotropic tensor grid whose θh nodes follow the material's NDF.
Pairs below the horizon are refused by name; an isotropic grid drops its nodes
below the horizon (the instrument cannot reach them) and marks them in `reach`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import from_half_diff, spherical

#: MERL's last node along θh and θd (bins i/90 for i < 90): an isotropic grid spans the same range.
MERL_TH_MAX = (89 / 90) ** 2 * np.pi / 2
MERL_TD_MAX = 89 / 90 * np.pi / 2


@dataclass
class Schedule:
    """Ordered nominal direction pairs (N, 3) and, for tensor grids in (θh, θd, φd), the grid."""

    wi: np.ndarray
    wo: np.ndarray
    kind: str
    #: (θh nodes, θd nodes, φd nodes) of a tensor grid, else None
    grid: tuple | None = None
    #: for a tensor grid: flat grid index of each measured pair, and the mask of reachable nodes
    #: (nodes with θh = 0 or θd = 0 are measured at φd = 0 only and copied along φd)
    index: np.ndarray | None = None
    reach: np.ndarray | None = None
    #: for full4d: the grid resolution n
    n: int | None = None
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.wi.shape[0])

    def subset(self, keep) -> "Schedule":
        """The readings where `keep` (N,) is true, in order (a tensor grid keeps its nodes: the others become
        unreached)."""
        keep = np.asarray(keep, dtype=bool)
        return Schedule(self.wi[keep], self.wo[keep], self.kind, grid=self.grid,
                        index=None if self.index is None else self.index[keep], reach=self.reach, n=self.n,
                        info=dict(self.info))

    def __repr__(self):
        return f"Schedule({self.kind}, {len(self)} pairs)"


def _check_hemisphere(wi, wo, what="schedule"):
    for name, w in (("wi", wi), ("wo", wo)):
        if w.ndim != 2 or w.shape[1] != 3:
            raise ValueError(f"{what}: {name} must have shape (N, 3), got {w.shape}")
        if not np.all(np.isfinite(w)):
            k = int(np.flatnonzero(~np.all(np.isfinite(w), axis=1))[0])
            raise ValueError(f"{what}: {name}[{k}] is not finite: {w[k].tolist()}")
        n = np.linalg.norm(w, axis=1)
        if np.any(n == 0):
            raise ValueError(f"{what}: {name}[{int(np.flatnonzero(n == 0)[0])}] has zero length")
        bad = np.flatnonzero(w[:, 2] / n <= 0)
        if bad.size:
            k = int(bad[0])
            th = np.degrees(np.arccos(np.clip(w[k, 2] / n[k], -1, 1)))
            raise ValueError(f"{what}: {name}[{k}] = {np.round(w[k], 4).tolist()} is outside the upper hemisphere "
                             f"(θ = {th:.1f}° ≥ 90°; {bad.size} of {len(w)} pairs are): a reflectometer measures "
                             f"reflection above the sample only")


def from_directions(wi, wo, kind: str = "list") -> Schedule:
    """A user's list of direction pairs (N, 3) each (normalized here)."""
    wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
    wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
    wi, wo = np.broadcast_arrays(wi, wo)
    _check_hemisphere(wi, wo)
    wi = wi / np.linalg.norm(wi, axis=1, keepdims=True)
    wo = wo / np.linalg.norm(wo, axis=1, keepdims=True)
    return Schedule(np.ascontiguousarray(wi), np.ascontiguousarray(wo), kind)


def from_angles(theta_i, phi_i, theta_o, phi_o) -> Schedule:
    """A user's list in angles (radians)."""
    ti, pi_, to, po = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64).ravel() for a in (theta_i, phi_i, theta_o, phi_o)))
    for name, t in (("theta_i", ti), ("theta_o", to)):
        bad = np.flatnonzero(~((t >= 0) & (t < np.pi / 2)))
        if bad.size:
            raise ValueError(f"schedule: {name}[{int(bad[0])}] = {np.degrees(t[bad[0]]):.2f}° is outside the upper "
                             f"hemisphere [0°, 90°)")
    return from_directions(spherical(ti, pi_), spherical(to, po))


def inplane(theta_i=None, theta_o=None) -> Schedule:
    """In-plane scan: every θi (radians, ≥ 0) × every signed θo (radians; > 0 on
    the specular side, φo = π; < 0 on the light's side, φo = 0)."""
    ti = np.radians(np.arange(0, 81, 10)) if theta_i is None else np.atleast_1d(np.asarray(theta_i, dtype=np.float64))
    to = np.radians(np.arange(-85, 86, 2.5)) if theta_o is None else np.atleast_1d(np.asarray(theta_o, dtype=np.float64))
    if np.any(~np.isfinite(ti)) or np.any((ti < 0) | (ti >= np.pi / 2)):
        raise ValueError("schedule: inplane theta_i must lie in [0°, 90°)")
    if np.any(~np.isfinite(to)) or np.any(np.abs(to) >= np.pi / 2):
        raise ValueError("schedule: inplane theta_o must lie in (−90°, 90°)")
    wi, wo = [], []
    for k, t in enumerate(ti):
        row = to if k % 2 == 0 else to[::-1]       # serpentine: the detector sweeps back and forth
        for o in row:
            wi.append(spherical(t, 0.0))
            wo.append(spherical(abs(o), np.pi if o >= 0 else 0.0))
    s = from_directions(np.array(wi), np.array(wo), kind="inplane")
    return s


def full4d(n: int = 8) -> Schedule:
    """Every (incident bin, outgoing bin) pair of gonio's n × n concentric grids: n⁴ pairs."""
    from ..microsurface import grid_centers

    if int(n) != n or n < 2:
        raise ValueError(f"schedule: full4d needs a grid resolution n ≥ 2, got {n}")
    c = np.asarray(grid_centers(int(n)), dtype=np.float64)
    m = c.shape[0]
    wi, wo = [], []
    for i in range(m):
        order = np.arange(m) if i % 2 == 0 else np.arange(m)[::-1]
        wi.append(np.repeat(c[i][None], m, 0))
        wo.append(c[order])
    s = from_directions(np.concatenate(wi), np.concatenate(wo), kind="full4d")
    s.n = int(n)
    return s


def theta_h_nodes(n: int) -> np.ndarray:
    """n θh nodes square-root spaced as MERL's, from 0 to MERL's last node."""
    return (np.linspace(0, 1, n) * np.sqrt(MERL_TH_MAX / (np.pi / 2))) ** 2 * (np.pi / 2)


def isotropic(n_theta_h: int = 24, n_theta_d: int = 24, n_phi_d: int = 12, theta_h=None, kind: str = "isotropic") -> Schedule:
    """A tensor grid in (θh, θd, φd); `theta_h` overrides the θh nodes (radians, increasing)."""
    for name, v in (("n_theta_h", n_theta_h), ("n_theta_d", n_theta_d), ("n_phi_d", n_phi_d)):
        if int(v) != v or v < 2:
            raise ValueError(f"schedule: {name} must be an integer ≥ 2, got {v}")
    th = theta_h_nodes(int(n_theta_h)) if theta_h is None else np.asarray(theta_h, dtype=np.float64)
    if th.ndim != 1 or th.size < 2 or np.any(np.diff(th) <= 0) or th[0] < 0 or th[-1] >= np.pi / 2:
        raise ValueError("schedule: theta_h nodes must increase strictly within [0, 90°)")
    td = np.linspace(0, MERL_TD_MAX, int(n_theta_d))
    pd = np.linspace(0, np.pi / 2, int(n_phi_d))
    TH, TD, PD = np.meshgrid(th, td, pd, indexing="ij")
    wi, wo = from_half_diff(TH, 0.0, TD, PD)
    reach = (wi[..., 2] > 1e-6) & (wo[..., 2] > 1e-6)
    # where θh = 0 or θd = 0, φd only rotates the pair about the normal (or changes nothing):
    # an isotropic BRDF has the same value, so only φd = 0 is measured there
    redundant = (TH == 0) | (TD == 0)
    redundant[..., 0] = False
    # order: θh outer, θd, then φd serpentine, as the arms would sweep
    idx = np.arange(TH.size).reshape(TH.shape)
    idx[:, 1::2, :] = idx[:, 1::2, ::-1]
    idx = idx.ravel()
    idx = idx[(reach & ~redundant).ravel()[idx]]
    s = Schedule(np.ascontiguousarray(wi.reshape(-1, 3)[idx]), np.ascontiguousarray(wo.reshape(-1, 3)[idx]), kind,
                 grid=(th, td, pd), index=idx, reach=reach)
    return s


def make(spec, **kw) -> Schedule:
    """A schedule from a name ('full4d', 'isotropic', 'inplane') and its keywords, or a Schedule as is."""
    if isinstance(spec, Schedule):
        return spec
    table = {"full4d": full4d, "isotropic": isotropic, "inplane": inplane}
    if isinstance(spec, str):
        if spec not in table:
            raise ValueError(f"schedule: unknown kind '{spec}' (one of {', '.join(table)}, 'adaptive', or a list of pairs)")
        return table[spec](**kw)
    if isinstance(spec, (tuple, list)) and len(spec) == 2:
        return from_directions(spec[0], spec[1])
    raise TypeError(f"schedule must be a name, a Schedule or a (wi, wo) pair of arrays, got {type(spec).__name__}")
