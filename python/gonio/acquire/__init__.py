"""Virtual acquisition: a simulated gonio-reflectometer and the image-based setups.

    m = gonio.acquire({"type": "roughconductor", "alpha": 0.1, "material": "Au"},
                      setup="gonio", schedule="isotropic", detector_aperture=math.radians(1),
                      positioning_error=math.radians(0.1), seed=1)
    m.bsdf          # the measured MERL table as a gonio BSDF
    m.samples       # every reading: nominal and actual directions, value, σ, exposure, time
    m.time          # seconds the campaign takes
    m.coverage      # bins measured / extrapolated / holes of MERL's domain
    m.error(truth)  # dense error against the ground truth (value, standard error)
    m.fit("roughconductor")   # gonio.fit on the measurement

Setups: ``"gonio"`` (two arms moved by a schedule: ``"isotropic"``, ``"full4d"``,
``"inplane"``, ``"adaptive"`` or a (wi, wo) list), ``"sphere"`` (Matusik et al.
2003) and ``"cylinders"`` (after Ngan et al. 2005). Every random draw comes from
`seed`. The modules' doc blocks state the models: `instrument` (optics,
positioning, cost), `noise` (the detector), `image_based`, `result` (tables,
coverage), `study` (error against count and time).
"""

from __future__ import annotations

import math
import os

import numpy as np

from . import schedule
from . import schedule as _S   # the module, under a name that `acquire(schedule=...)` does not shadow
from .image_based import Rig
from .instrument import Arms, Optics, Samples
from .noise import Sensor
from .result import Coverage, Measurement

SETUPS = ("gonio", "sphere", "cylinders")
OUTPUTS = ("merl", "tabulated")

__all__ = ["acquire", "schedule", "Optics", "Arms", "Sensor", "Rig", "Samples", "Coverage", "Measurement", "SETUPS"]


def _as_bsdf(bsdf):
    from .. import _bsdf, measured

    if isinstance(bsdf, dict):
        return _bsdf.load(bsdf)
    if isinstance(bsdf, (str, os.PathLike)):
        if not os.path.exists(bsdf):
            raise FileNotFoundError(f"{bsdf}: no such file")
        return measured.load(bsdf)
    if callable(getattr(bsdf, "eval", None)):
        return bsdf
    raise TypeError(f"acquire: bsdf must be a dictionary, a measured file or a BSDF, got {type(bsdf).__name__}")


def _dc(cls, given, kw, names):
    """A dataclass from an instance, a dict, or the keywords among `names` (the shortcuts)."""
    if isinstance(given, cls):
        obj = given
        extra = {k: kw.pop(k) for k in names if k in kw and kw[k] is not None}
        if extra:
            import dataclasses
            obj = dataclasses.replace(obj, **extra)
        return obj
    d = dict(given or {})
    for k in names:
        if k in kw:
            v = kw.pop(k)
            if v is not None:
                d[k] = v
    return cls(**d)


def acquire(bsdf, setup: str = "gonio", schedule="isotropic", output: str = "merl", *, optics=None, arms=None,
            sensor=None, rig=None, fill_radius: float | None = 2.0, seed: int = 0, progress: bool = False, out=None,
            schedule_options: dict | None = None, **kw) -> Measurement:
    """Measure `bsdf` (a dictionary, a measured file or a BSDF) with a virtual instrument.

    setup: 'gonio', 'sphere' or 'cylinders'. schedule (gonio): 'isotropic',
    'full4d', 'inplane', 'adaptive', a `gonio.acquire.schedule.Schedule` or a
    (wi, wo) pair of (N, 3) arrays; `schedule_options` are its keywords (e.g.
    n_theta_h, n for full4d). output: 'merl' or 'tabulated' (full4d only).
    optics / arms / sensor / rig: `Optics`, `Arms`, `Sensor`, `Rig` (or dicts; the
    image-based setups' sensor defaults to `Sensor.camera_defaults()`);
    their fields may also be given as keywords (detector_aperture,
    source_divergence, optics_samples, arm_speed, settle, positioning_error,
    exposure, sensitivity, read_noise, full_well, gain, bits, bracket_factor,
    brackets, readout, noise, resolution, spp, lights, ...). fill_radius: scattered
    readings fill empty MERL bins this many steps away (None: all of them, no holes).
    out: also write the table there. Every random draw comes from `seed`.
    """
    if setup not in SETUPS:
        raise ValueError(f"acquire: unknown setup '{setup}' (one of {', '.join(SETUPS)})")
    if output not in OUTPUTS:
        raise ValueError(f"acquire: unknown output '{output}' (one of {', '.join(OUTPUTS)})")
    import dataclasses

    kw = dict(kw)
    optics = _dc(Optics, optics, kw, [f.name for f in dataclasses.fields(Optics)])
    arms = _dc(Arms, arms, kw, [f.name for f in dataclasses.fields(Arms)])
    if sensor is None and setup != "gonio":
        sensor = Sensor.camera_defaults()
    sensor = _dc(Sensor, sensor, kw, [f.name for f in dataclasses.fields(Sensor)])
    rig = _dc(Rig, rig, kw, [f.name for f in dataclasses.fields(Rig)])
    if kw:
        raise TypeError(f"acquire: unknown keyword{'s' if len(kw) > 1 else ''} {', '.join(map(repr, kw))}")
    if out is not None:
        from .._atomic import output_folder_problem

        problem = output_folder_problem(out)
        if problem:
            raise ValueError(f"out={os.fspath(out)}: {problem}")
    b = _as_bsdf(bsdf)
    rng = np.random.default_rng(seed)
    from . import result as R

    bar = None
    if setup == "gonio":
        from . import instrument

        opts = dict(schedule_options or {})
        pilot = None
        if isinstance(schedule, str) and schedule == "adaptive":
            sched, pilot = instrument.adaptive(b, optics, arms, sensor, rng, **opts)
        else:
            sched = _S.make(schedule, **opts) if isinstance(schedule, str) else _S.make(schedule)
        clear = optics.clears_horizon(sched.wi, sched.wo)
        dropped = int((~clear).sum())
        if dropped == len(sched):
            raise ValueError(f"optics: every scheduled reading has a cone crossing the horizon (detector_aperture "
                             f"{math.degrees(optics.detector_aperture):.2f}°, source_divergence "
                             f"{math.degrees(optics.source_divergence):.2f}°): nothing can be measured")
        if dropped and output == "tabulated":
            raise ValueError(f"optics: {dropped} readings of the full4d grid have a cone crossing the horizon; a "
                             f"tabulated table needs every bin: narrow detector_aperture / source_divergence or use "
                             f"output='merl'")
        if dropped:
            sched = sched.subset(clear)
        if output == "tabulated" and sched.n is None:
            raise ValueError("acquire: output 'tabulated' needs the 'full4d' schedule (its bins are the table's)")
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=len(sched), desc=f"acquire {setup}/{sched.kind}", unit="reading")
        s = instrument.measure(b, sched, optics, arms, sensor, rng, progress=bar.update if bar else None)
        total = float(s.time.sum()) + (float(pilot.time.sum()) if pilot is not None else 0.0)
        info = {"schedule": sched.kind, "readings": len(s) + (len(pilot) if pilot is not None else 0),
                "dropped_at_horizon": dropped,
                "time_moving": float(s.time_moving.sum()) + (float(pilot.time_moving.sum()) if pilot is not None else 0.0)}
        if pilot is not None:
            info["pilot"] = pilot
            info["theta_h_nodes"] = sched.grid[0]
        if output == "tabulated":
            table = R.gbtf_from_full4d(sched, s.value)
            meas = Measurement(R.load_gbtf_table(table), s, total, None, "tabulated", table, setup, info)
        else:
            if sched.grid is not None:
                table, state = R.merl_from_grid(sched, s.value)
            else:
                table, state = R.merl_from_scattered(s.wi, s.wo, s.value, fill_radius=fill_radius)
            meas = Measurement(R.load_merl_table(table), s, total, Coverage.of(state), "merl", table, setup, info)
    else:
        if output != "merl":
            raise ValueError(f"acquire: the {setup} setup bins its pixels into a MERL table: output must be 'merl'")
        if schedule is not None and not (isinstance(schedule, str) and schedule == "isotropic"):
            raise ValueError(f"acquire: the {setup} setup has no arm schedule (its light positions are rig.lights)")
        from . import image_based

        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=rig.lights, desc=f"acquire {setup}", unit="image")
        px, total = image_based.photograph(b, setup, rig, sensor, rng, progress=bar.update if bar else None)
        n = len(px["wi"])
        s = Samples(wi=px["wi"], wo=px["wo"], value=px["value"], sigma=px["sigma"], truth=px["truth_pixel"],
                    exposure=px["exposure"], saturated=px["saturated"].astype(bool), time=np.full(n, total / max(n, 1)),
                    time_moving=np.full(n, px["time_moving"] / max(n, 1)))
        table, state = R.merl_from_scattered(s.wi, s.wo, s.value, fill_radius=fill_radius)
        meas = Measurement(R.load_merl_table(table), s, float(total), Coverage.of(state), "merl", table, setup,
                           {"images": px["images"], "pixels_per_image": px["pixels_per_image"], "readings": n,
                            "time_moving": px["time_moving"]})
    if bar is not None:
        bar.close()
    if out is not None:
        meas.save(out)
    return meas


# `gonio.acquire` is this function (the package re-exports it); the package's classes hang off it.
for _name in ("schedule", "Optics", "Arms", "Sensor", "Rig", "Samples", "Coverage", "Measurement", "SETUPS"):
    setattr(acquire, _name, globals()[_name])
del _name
