"""The report of a fit: JSON, a PNG of lobes (measured vs fit and their
difference, four viewing directions) and an HTML page showing both.

A rendered sphere (measured vs fit) is not part of the report yet: it needs
the renderer, which lives on another branch.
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


def save(result, report_dir, html: bool = True, png: bool = True) -> dict:
    """Write report.json (+ lobes.png, report.html) for a FitResult into
    `report_dir`, whole or not at all (built aside, then moved into place)."""
    d = Path(report_dir)
    d.parent.mkdir(parents=True, exist_ok=True)
    with building_folder(d) as tmp:
        names = _write(result, Path(tmp), html, png)
    return {k: os.fspath(d / v) for k, v in names.items()}


def _write(result, d: Path, html: bool, png: bool) -> dict:
    out = {"json": "report.json"}
    result.to_json(d / "report.json")
    png_bytes = None
    if png:
        import matplotlib.pyplot as plt
        target = result._target_obj
        if target is None:
            from . import measured
            target = measured.load(result.target)
        title = f"{result.model} fit to {Path(result.target).name}: " + ", ".join(f"{k} {v:.4g}" for k, v in result.error.items())
        fig = lobes_figure(target, result.bsdf, title)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=80)
        plt.close(fig)
        png_bytes = buf.getvalue()
        write_bytes(d / "lobes.png", png_bytes)
        out["png"] = "lobes.png"
    if html:
        rows = "".join(f"<tr><td>{_html.escape(k)}</td><td>{v:.5g}</td><td>{result.lambert_error[k]:.5g}</td></tr>" for k, v in result.error.items())
        img = f'<img src="data:image/png;base64,{base64.b64encode(png_bytes).decode()}" style="max-width:100%">' if png_bytes else ""
        page = f"""<!doctype html><html><head><meta charset="utf-8"><title>gonio fit: {_html.escape(result.model)}</title>
<style>body{{font-family:sans-serif;margin:2em}} td,th{{padding:2px 10px;text-align:left}} pre{{background:#f4f4f4;padding:1em}}</style></head><body>
<h1>{_html.escape(result.model)} fitted to {_html.escape(Path(result.target).name)}</h1>
<p>metric optimized: <b>{_html.escape(result.metric)}</b>, lobes: {result.lobes}, starts: {result.starts},
evaluations: {result.nfev}, time: {result.time:.2f} s, {result.samples} direction pairs (θ ≤ 80°).</p>
<table><tr><th>metric</th><th>fit</th><th>Lambert only</th></tr>{rows}</table>
<h2>Parameters (gonio.load accepts this)</h2><pre>{_html.escape(json.dumps(result.params, indent=2))}</pre>
<h2>Lobes: measured vs fit, and the difference</h2>{img}
<p>(A rendered sphere, measured vs fit, is not in this report yet.)</p></body></html>"""
        write_text(d / "report.html", page)
        out["html"] = "report.html"
    return out
