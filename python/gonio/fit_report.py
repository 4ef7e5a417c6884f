"""The report of a fit: report.json, the exports (fit_export: JSON, Mitsuba
XML, glTF, OpenPBR, each with its own error), a PNG of lobes (measured vs fit
and their difference, four viewing directions), rendered spheres (measured
vs fit, side by side under an environment map, by gonio's renderer; the
measured one through the `measured` BSDF) and an HTML page showing them.
"""

from __future__ import annotations

import base64
import html as _html
import io
import json
import os
from pathlib import Path

import numpy as np

from ._atomic import building_folder, write_bytes, write_text

VIEWS_DEG = (0.0, 30.0, 60.0, 75.0)


def _dirs_from_theta(theta, phi=0.0):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1).astype(np.float32)


def lobes_figure(measured, fitted, title: str = "", views=VIEWS_DEG, res: int = 96):
    """Figure: per viewing angle θo, the in-plane lobe f·cos θi (measured solid,
    fit dashed), and hemisphere maps (orthographic, seen from above) of the
    measured and fitted f·cos θi and their difference (fit − measured)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, len(views), figsize=(3.2 * len(views), 12.0))
    ys, xs = np.mgrid[-1:1:res * 1j, -1:1:res * 1j]
    inside = xs**2 + ys**2 < 1
    wi_map = np.stack([xs, ys, np.sqrt(np.clip(1 - xs**2 - ys**2, 0, 1))], -1).reshape(-1, 3).astype(np.float32)
    th = np.linspace(-np.pi / 2 * 0.999, np.pi / 2 * 0.999, 361)
    wi_line = _dirs_from_theta(np.abs(th), np.where(th < 0, np.pi, 0.0))
    for k, v in enumerate(views):
        wo = _dirs_from_theta(np.radians(v))[None]
        # in-plane lobe: wi in the plane of wo, θi signed (negative = mirror side of wo at φ = π)
        fm = np.asarray(measured.eval(wi_line, np.repeat(wo, len(th), 0))) * wi_line[:, 2:3]
        ff = np.asarray(fitted.eval(wi_line, np.repeat(wo, len(th), 0))) * wi_line[:, 2:3]
        ax = axes[0, k]
        for c, col in enumerate(("tab:red", "tab:green", "tab:blue")):
            ax.plot(np.degrees(th), fm[:, c], color=col, lw=1.5, label="measured" if c == 1 else None)
            ax.plot(np.degrees(th), ff[:, c], color=col, lw=1.2, ls="--", label="fit" if c == 1 else None)
        ax.set_title(f"θo = {v:g}°: in-plane f·cos θi")
        ax.set_xlabel("θi (°, negative: opposite side)")
        if k == 0:
            ax.legend(fontsize=8)
        wos = np.repeat(wo, wi_map.shape[0], 0)
        mm = (np.asarray(measured.eval(wi_map, wos)) * wi_map[:, 2:3]).mean(-1).reshape(res, res)
        mf = (np.asarray(fitted.eval(wi_map, wos)) * wi_map[:, 2:3]).mean(-1).reshape(res, res)
        vmax = max(float(np.nanmax(np.where(inside, mm, 0))), float(np.nanmax(np.where(inside, mf, 0))), 1e-6)
        for row, img, lab in ((1, mm, "measured"), (2, mf, "fit")):
            a = axes[row, k]
            a.imshow(np.where(inside, img, np.nan), origin="lower", extent=(-1, 1, -1, 1), vmin=0, vmax=vmax, cmap="magma")
            a.set_title(f"{lab}, θo = {v:g}°")
            a.set_axis_off()
        d = np.where(inside, mf - mm, np.nan)
        lim = max(float(np.nanmax(np.abs(d))), 1e-6)
        a = axes[3, k]
        im = a.imshow(d, origin="lower", extent=(-1, 1, -1, 1), vmin=-lim, vmax=lim, cmap="RdBu_r")
        a.set_title(f"fit − measured (±{lim:.3g})")
        a.set_axis_off()
        fig.colorbar(im, ax=a, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- rendered spheres

def studio_envmap(height: int = 64) -> np.ndarray:
    """A procedural lat-long studio (row 0 = zenith, +y up as Mitsuba's envmap): a dim
    blue-grey sky over a darker floor, a large warm soft box above and behind the
    camera of `sphere_scene` (φ = π is toward it) and a narrow bright strip light to
    its side, so that both rough and sharp lobes show a highlight. No data file needed."""
    h, w = height, 2 * height
    th = (np.arange(h) + 0.5) / h * np.pi
    ph = (np.arange(w) + 0.5) / w * 2 * np.pi
    T, P = np.meshgrid(th, ph, indexing="ij")
    img = np.where((T < np.pi / 2)[..., None], [0.30, 0.34, 0.40], [0.08, 0.07, 0.06]) * np.ones((h, w, 3))
    box = (np.abs(T - 0.8) < 0.3) & (np.abs(P - 3.7) < 0.45)
    strip = (np.abs(T - 1.3) < 0.05) & (np.abs(P - 2.5) < 0.5)
    img[box] = [6.0, 5.4, 4.6]
    img[strip] = [14.0, 14.0, 14.0]
    return img.astype(np.float32)


def sphere_scene(bsdf: dict, envmap: str, res: int, spp: int) -> dict:
    """A sphere of `bsdf` under `envmap`, seen from +z with +y up (Mitsuba's envmap frame)."""
    from .render import look_at

    return {"type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective", "fov": 30, "to_world": look_at((0, 0.6, 5), (0, 0, 0), (0, 1, 0)),
                       "film": {"type": "hdrfilm", "width": res, "height": res},
                       "sampler": {"type": "independent", "sample_count": spp}},
            "ball": {"type": "sphere", "radius": 1.0, "bsdf": bsdf},
            "sky": {"type": "envmap", "filename": os.fspath(envmap)}}


def _target_dict(result) -> dict | None:
    """The measured material as a dictionary the renderer takes (None for a Python-only target)."""
    t = result._target_obj
    if t is not None and hasattr(t, "params"):
        return t.params
    if t is None and os.path.isfile(result.target):
        from .measured import kind
        return {"type": kind(result.target), "filename": os.fspath(Path(result.target).resolve())}
    return None


def render_spheres(result, envmap=None, res: int = 96, spp: int = 16) -> dict:
    """{'measured': image, 'fit': image} (linear RGB), rendered by gonio under `envmap`
    (a .exr/.hdr path; default `studio_envmap()`). 'measured' is missing for a Python-only target."""
    import tempfile
    from .render import render, write_image

    with tempfile.TemporaryDirectory(prefix="gonio-report-") as tmp:
        if envmap is None:
            envmap = os.path.join(tmp, "studio.exr")
            write_image(studio_envmap(), envmap)
        out = {}
        src = _target_dict(result)
        if src is not None:
            out["measured"] = render(sphere_scene(src, envmap, res, spp), seed=0)
        out["fit"] = render(sphere_scene(result.params, envmap, res, spp), seed=0)
    return out


def spheres_figure(images: dict, title: str = ""):
    """The rendered spheres side by side (sRGB, the same exposure for all)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(images), figsize=(3.4 * len(images), 3.7), squeeze=False)
    for ax, (label, img) in zip(axes[0], images.items()):
        ax.imshow(_srgb(img))
        ax.set_title(label)
        ax.set_axis_off()
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def _srgb(img: np.ndarray) -> np.ndarray:
    x = np.clip(np.nan_to_num(np.asarray(img, dtype=np.float64)), 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


# ----------------------------------------------------------------------------- the report

def save(result, report_dir, html: bool = True, png: bool = True, exports: bool = True, envmap=None, refit: bool = True) -> dict:
    """Write report.json, the exports, lobes.png, spheres.png and report.html for a FitResult; returns their paths.
    A model declared in Python (`UserModel`) gets neither exports nor a rendered sphere: gonio cannot load it.
    The folder is written whole or not at all: built aside, then moved into place (a full disk or Ctrl-C
    leaves `report_dir` as it was)."""
    d = Path(report_dir)
    d.parent.mkdir(parents=True, exist_ok=True)
    with building_folder(d) as tmp:
        out = _write(result, Path(tmp), html, png, exports, envmap, refit)

    def moved(p):  # where each file is now, not where it was built
        return [moved(x) for x in p] if isinstance(p, list) else os.fspath(d / os.path.relpath(p, tmp))

    return {k: moved(v) for k, v in out.items()}


def _write(result, d: Path, html: bool, png: bool, exports: bool, envmap, refit: bool) -> dict:
    loadable = result._build is None
    out = {"json": os.fspath(d / "report.json")}
    entries = _exports(result, d, refit) if exports and loadable else []
    data = result.to_dict()
    data["exports"] = [{**e, "path": os.path.basename(e["path"])} for e in entries]
    write_text(d / "report.json", json.dumps(data, indent=2, default=_json_default))
    pngs = {}
    if png:
        pngs["lobes"] = _png(lobes_figure(_target_bsdf(result), result.bsdf, _title(result)))
        if loadable:
            pngs["spheres"] = _png(spheres_figure(render_spheres(result, envmap=envmap), _title(result)))
        for k, b in pngs.items():
            write_bytes(d / f"{k}.png", b)
        out["png"] = os.fspath(d / "lobes.png")
        if "spheres" in pngs:
            out["spheres"] = os.fspath(d / "spheres.png")
    if html:
        write_text(d / "report.html", _page(result, data, pngs))
        out["html"] = os.fspath(d / "report.html")
    out["exports"] = [e["path"] for e in entries]
    return out


def _exports(result, d: Path, refit: bool) -> list:
    import re
    from . import fit_export
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{Path(result.target).stem}__{result.model}").strip("_")[:80]
    return fit_export.export(result, d / "exports", stem=stem, refit=refit)


def _target_bsdf(result):
    if result._target_obj is not None:
        return result._target_obj
    from . import measured
    return measured.load(result.target)


def _title(result) -> str:
    return f"{result.model} fit to {Path(result.target).name}: " + ", ".join(f"{k} {v:.4g}" for k, v in result.error.items())


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return buf.getvalue()


def _img(b: bytes | None) -> str:
    return f'<img src="data:image/png;base64,{base64.b64encode(b).decode()}" style="max-width:100%">' if b else ""


def _exports_table(entries: list, metric: str) -> str:
    if not entries:
        return "<p>(no exports written)</p>"
    rows = "".join(f"<tr><td>{_html.escape(e['format'])}</td><td>{_html.escape(e['path'])}</td>"
                   f"<td>{e['error'][metric]:.5g} ± {e['stderr'][metric]:.2g}</td><td>{_html.escape('; '.join(e['notes']))}</td></tr>"
                   for e in entries)
    return (f"<table><tr><th>format</th><th>file (exports/)</th><th>dense {_html.escape(metric)} error, read back</th>"
            f"<th>mapping notes</th></tr>{rows}</table>")


def _peaks(p: dict) -> str:
    return ", ".join(f"θo = {k}°: {v:.3g}" for k, v in p.items()) or "not measured"


def _dense(result, metric: str) -> str:
    v = result.validation.get(metric)
    return f"{v['value']:.5g} ± {v['stderr']:.2g}" if v else "not measured"


def _physical(result) -> str:
    """Plausibility, warnings and the parameters left out, as the fit reports them."""
    e = _html.escape
    head = (f"<p>Largest directional albedo of the fit: {result.albedo_max:.4g} at θo = {result.albedo_theta:.3g}°; "
            f"<b>{'physically plausible' if result.physical else 'NOT physically plausible'}</b>.</p>")
    warn = "".join(f"<li>{e(w)}</li>" for w in result.warnings)
    left = "".join(f"<li>{e(k)}: {e(str(v))}</li>" for k, v in result.not_fitted.items())
    return (head + (f"<p>Warnings:</p><ul>{warn}</ul>" if warn else "")
            + (f"<p>Declared parameters not fitted, and why:</p><ul>{left}</ul>" if left else ""))


def _json_default(x):
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _page(result, data: dict, pngs: dict) -> str:
    e = _html.escape
    rows = "".join(f"<tr><td>{e(k)}</td><td>{v:.5g}</td><td>{result.lambert_error[k]:.5g}</td><td>{_dense(result, k)}</td></tr>"
                   for k, v in result.error.items())
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>gonio fit: {e(result.model)}</title>
<style>body{{font-family:sans-serif;margin:2em}} td,th{{padding:2px 10px;text-align:left}} pre{{background:#f4f4f4;padding:1em}}</style></head><body>
<h1>{e(result.model)} fitted to {e(Path(result.target).name)}</h1>
<p>metric optimized: <b>{e(result.metric)}</b>, lobes: {result.lobes}, starts: {result.starts},
evaluations: {result.nfev}, time: {result.time:.2f} s, {result.samples} direction pairs (θ ≤ 80°).</p>
<table><tr><th>metric</th><th>on the fit's pairs</th><th>Lambert only</th><th>dense, held out (FitResult.validation)</th></tr>{rows}</table>
<p>In-plane peak ratio fit/measured at the mirror direction: {_peaks(result.peak_ratio)}.</p>
{_physical(result)}
<h2>Exports, each read back from its file and compared with the data</h2>{_exports_table(data["exports"], result.metric)}
<h2>Rendered: measured vs fit, under the same environment map</h2>{_img(pngs.get("spheres")) or "<p>(not rendered: a model declared in Python, or no PNGs asked for)</p>"}
<h2>Parameters (gonio.load accepts this)</h2><pre>{e(json.dumps(result.params, indent=2))}</pre>
<h2>Lobes: measured vs fit, and the difference</h2>{_img(pngs.get("lobes"))}
</body></html>"""
