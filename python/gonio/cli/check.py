"""`gonio check`: verify a BSDF from the command line (exit 1 when a check fails).

    gonio check '{"type": "diffuse", "reflectance": 0.8}'
    gonio check material.json --json
    gonio check my_bsdf.py:MyBSDF          # a user's Python BSDF (class or object)
    gonio check '{"type": "dielectric"}' --sweep 3
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import sys

QUICK = dict(samples=200_000, grid=(25, 51), consistency_samples=30_000, furnace_samples=50_000)


def add_parser(sub):
    p = sub.add_parser("check", help="verify a BSDF: reciprocity, energy, sampling (chi-square), white furnace",
                       description="Run gonio's property checks on a BSDF given as a JSON dictionary, a JSON file, "
                                   "or a Python file and name (FILE.py:NAME, a class or an object of the BSDF protocol). "
                                   "Exit status: 0 all passed, 1 a check failed, 2 bad input.")
    p.add_argument("bsdf", help="a JSON dictionary, FILE.json, or FILE.py:NAME")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--only", help="comma-separated checks to run (finite,reciprocity,energy,weight,pdf,chi2,furnace)")
    p.add_argument("--samples", type=int, help="chi-square samples per direction (default 1000000)")
    p.add_argument("--grid", help="chi-square cells as PHIxCOS (default 50x101)")
    p.add_argument("--quick", action="store_true", help="smaller sample counts (about 5x faster, less sensitive)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--plot-dir", help="where failed chi-square tests write their PNG (default: TMPDIR/gonio-check)")
    p.add_argument("--sweep", nargs="?", type=int, const=3, metavar="N",
                   help="check a grid of N values (default 3) per parameter not given, within the declared ui ranges")
    p.add_argument("--max-cases", type=int, default=27,
                   help="largest full grid for --sweep; beyond it one parameter is varied at a time (default 27)")
    return p


def _load_py(spec: str):
    path, _, name = spec.rpartition(":")
    if not os.path.isfile(path):
        raise OSError(f"{path}: no such Python file")
    from . import UserError

    modspec = importlib.util.spec_from_file_location("gonio_user_bsdf", path)
    mod = importlib.util.module_from_spec(modspec)
    sys.path.insert(0, os.path.dirname(os.path.abspath(path)))
    try:
        modspec.loader.exec_module(mod)
    except SyntaxError as e:
        raise UserError(f"{path}: line {e.lineno}: {e.msg}") from None
    except Exception as e:  # the user's module failed while it ran: say where, without our traceback
        raise UserError(f"{path}: {_where(e, path)}{type(e).__name__}: {e}") from None
    finally:
        sys.path.pop(0)
    if not hasattr(mod, name):
        raise ValueError(f"{path}: defines no '{name}'")
    obj = getattr(mod, name)
    try:
        if isinstance(obj, type):
            obj = obj()
        elif callable(obj) and not hasattr(obj, "eval"):
            obj = obj()
    except Exception as e:
        raise UserError(f"{path}: making '{name}': {_where(e, path)}{type(e).__name__}: {e}") from None
    return obj


def _where(e: BaseException, path: str) -> str:
    """'line N: ' of the innermost frame of `path` in e's traceback, if there is one."""
    import traceback

    target = os.path.abspath(path)
    lines = [f.lineno for f in traceback.extract_tb(e.__traceback__) if os.path.abspath(f.filename) == target]
    return f"line {lines[-1]}: " if lines else ""


def _parse_input(text: str):
    """-> ('dict', dict) or ('object', obj)."""
    from .._bsdf import bsdf_dict

    t = text.strip()
    if ":" in t and t.rpartition(":")[0].endswith(".py"):
        return "object", _load_py(t)
    if t.endswith(".py"):
        raise ValueError(f"{t}: say which BSDF in it to check, as {t}:NAME (a class or an object)")
    return "dict", bsdf_dict(t)   # a BSDF dictionary, or the material of a saved fit


def sweep_cases(d: dict, n: int, max_cases: int) -> list[dict]:
    """Dictionaries over a grid of declared parameter values (those not given in `d`)."""
    import gonio

    if n < 1:
        raise ValueError(f"--sweep: need at least 1 value per parameter, got {n}")
    if "type" not in d:
        raise ValueError("--sweep needs a dictionary with a 'type'")
    m = gonio.model(d["type"])
    axes = []
    for p in m["params"]:
        if p["name"] in d or p["default"] is None:
            continue      # given, or an optional alternative (e.g. 'eta' instead of 'int_ior')
        kind = p["kind"]
        lo, hi = p["ui_min"], p["ui_max"]
        if kind in ("float", "rgb", "int", "ior") and hi > lo:
            vals = [lo + (hi - lo) * (k + 0.5) / n for k in range(n)] if n > 1 else [0.5 * (lo + hi)]
            if kind == "int":
                vals = sorted({int(round(v)) for v in vals})
            axes.append((p["name"], vals))
        elif kind == "bool":
            axes.append((p["name"], [False, True]))
        elif kind == "enum":
            axes.append((p["name"], list(p["options"])))
    if not axes:
        return [dict(d)]
    total = 1
    for _, v in axes:
        total *= len(v)
    if total <= max_cases:
        return [{**d, **dict(zip([a for a, _ in axes], combo))} for combo in itertools.product(*[v for _, v in axes])]
    cases = []
    for name, vals in axes:          # one parameter at a time, the others at their defaults
        for v in vals:
            cases.append({**d, name: v})
    return cases


def run(args) -> int:
    import gonio

    opts = dict(QUICK) if args.quick else {}
    if args.samples is not None:
        opts["samples"] = args.samples
    if args.grid:
        try:
            gx, gy = (int(x) for x in args.grid.lower().split("x"))
        except ValueError:
            raise ValueError(f"--grid must look like 50x101, got {args.grid!r}") from None
        opts["grid"] = (gx, gy)
    if args.only:
        opts["only"] = [s.strip() for s in args.only.split(",") if s.strip()]
    opts["seed"] = args.seed
    if args.plot_dir:
        opts["plot_dir"] = args.plot_dir

    kind, what = _parse_input(args.bsdf)
    if args.sweep is None:
        bsdf = gonio.load(what) if kind == "dict" else what
        rep = gonio.check(bsdf, **opts)
        print(rep.to_json(indent=2) if args.json else rep.to_text())
        return 0 if rep.passed else 1

    if kind != "dict":
        raise ValueError("--sweep needs a BSDF dictionary (it varies the declared parameters)")
    cases = sweep_cases(what, args.sweep, args.max_cases)
    n_dirs = len(opts.get("chi2_theta", (10.0, 45.0, 80.0))) + 1
    opts["n_tests"] = len(cases) * n_dirs            # Šidák over every χ² test of the sweep
    results, n_failed = [], 0
    for d in cases:
        varied = {k: v for k, v in d.items() if k not in what or k == "type"}
        label = json.dumps(varied)
        try:
            rep = gonio.check(gonio.load(d), **opts)
        except (ValueError, TypeError) as e:
            n_failed += 1
            results.append({"params": d, "passed": False, "error": str(e)})
            if not args.json:
                print(f"FAIL  {label}  cannot load: {e}", flush=True)
            continue
        n_failed += not rep.passed
        results.append({"params": d, **rep.to_dict()})
        if not args.json:
            extra = "" if rep.passed else "  failed: " + ", ".join(f"{r.name} ({r.figure_text})" for r in rep.rows if r.verdict == "FAIL")
            print(f"{'pass' if rep.passed else 'FAIL'}  {label}{extra}", flush=True)
    if args.json:
        print(json.dumps({"cases": results, "failed": n_failed}, indent=2, default=_default))
    else:
        print(f"{len(cases) - n_failed} of {len(cases)} parameter sets passed")
    return 0 if n_failed == 0 else 1


def _default(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")
