"""`gonio plot KIND BSDF... -o FILE`: the pictures of gonio.plot from the command line.

A BSDF argument is a JSON dictionary ('{"type": "diffuse", "reflectance": 0.3}'), a
.json file holding one or a saved fit (`gonio fit -o DIR` writes DIR/report.json), or a
model name alone ('diffuse'); for `fresnel` also a material name ('water', 'Au') or a
relative IOR (1.5).
"""

from __future__ import annotations

KINDS = ("lobe", "lobe3d", "slice", "albedo", "fresnel", "appearance")


def add_parser(sub):
    p = sub.add_parser("plot", help="draw lobes, slices, albedo, Fresnel curves or appearance panels",
                       description=__doc__)
    p.add_argument("kind", choices=KINDS, help="which picture")
    p.add_argument("bsdf", nargs="*", help="BSDF dictionaries (JSON) or model names; several are overlaid")
    p.add_argument("-o", "--out", required=True, help="output file: .png, .svg or .pdf")
    p.add_argument("--mode", choices=("luminance", "rgb"), help="luminance or the R, G, B channels")
    p.add_argument("--scale", choices=("linear", "log"), help="linear or logarithmic values")
    p.add_argument("--size", default=None, help="WIDTHxHEIGHT in pixels, e.g. 1000x320")
    p.add_argument("--theta", type=float, nargs="+", help="viewing angles θo in degrees (lobe: several; lobe3d, appearance: one)")
    p.add_argument("--phi-d", type=float, default=90.0, help="slice: the difference azimuth φd in degrees (90)")
    p.add_argument("--linear-theta-h", action="store_true", help="slice: a linear θh axis instead of square-root")
    p.add_argument("--cosine", action="store_true", help="lobe, lobe3d: plot f·|cos θi| instead of f")
    p.add_argument("--label", action="append", help="legend label, once per BSDF")
    p.add_argument("--spp", type=int, default=16, help="appearance: samples per pixel for the sky (16)")
    return p


def _item(text: str, kind: str):
    from .._bsdf import bsdf_dict

    s = text.strip()
    if s.startswith(("{", "[")) or s.lower().endswith(".json"):
        return bsdf_dict(s, where=f"BSDF argument {text!r}")
    if kind == "fresnel":
        try:
            return float(s)
        except ValueError:
            import gonio

            if s in {m["name"] for m in gonio.models()}:
                return {"type": s}
            return s
    return {"type": s}


def _size(text):
    if text is None:
        return None
    try:
        w, h = text.lower().split("x")
        return int(w), int(h)
    except ValueError:
        raise ValueError(f"'--size' must look like 1000x320, got {text!r}") from None


def run(args) -> int:
    from .. import plot
    from .._plotbase import check_out

    check_out(args.out)
    items = [_item(t, args.kind) for t in args.bsdf]
    if not items:
        if args.kind != "fresnel":
            raise ValueError(f"'gonio plot {args.kind}' needs at least one BSDF, e.g. '{{\"type\": \"diffuse\"}}'")
        items = ["water", "glass", "diamond", "Au", "Ag"]
    kw = {}
    if args.mode:
        kw["mode"] = args.mode
    if args.scale:
        kw["scale"] = args.scale
    if args.label:
        kw["labels"] = args.label
    size = _size(args.size)
    if size:
        kw["size"] = size
    k = args.kind
    if k in ("lobe", "lobe3d") and args.cosine:
        kw["cosine"] = True
    if args.theta:
        if k == "lobe":
            kw["thetas"] = args.theta
        elif k in ("lobe3d", "appearance"):
            if len(args.theta) != 1:
                raise ValueError(f"'--theta': {k} takes one viewing angle")
            kw["theta_o"] = args.theta[0]
        else:
            raise ValueError(f"'--theta' does not apply to {k}")
    if k == "slice":
        kw["phi_d"] = args.phi_d
        kw["sqrt_theta_h"] = not args.linear_theta_h
    if k == "appearance":
        kw["spp"] = args.spp
    fig = getattr(plot, k)(items, out=args.out, **kw)
    plot.close(fig)
    print(args.out)
    return 0
