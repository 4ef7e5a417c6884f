"""`gonio fit FILE|DIR --model NAME [--model NAME ...]`: fit models to measured files."""

from __future__ import annotations

import json
import os
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("fit", help="fit analytic models to measured BRDF files (.bsdf, .binary)",
                       description="Fit analytic models to a measured file, or to every file of a folder "
                                   "(every file x model on all cores, or on a Dask cluster), and report the errors.")
    p.add_argument("target", help="a .bsdf / .binary file, or a folder of them")
    p.add_argument("--model", "-m", action="append", required=True, help="model to fit (repeat for several)")
    p.add_argument("--metric", default="rms", choices=("rms", "log", "cbrt"), help="metric to minimize (default rms)")
    p.add_argument("--lobes", type=int, choices=(1, 2, 3), default=None,
                   help="1: the model alone; 2: model + Lambert (default); 3: two lobes of the model (coat + base) + Lambert")
    p.add_argument("--starts", type=int, default=4, help="starting points per fit (default 4)")
    p.add_argument("--samples", type=int, default=6000, help="direction pairs compared (default 6000)")
    p.add_argument("--fixed", action="append", default=[], metavar="NAME=VALUE", help="hold a parameter (JSON value)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("-o", "--output", default=None, metavar="REPORT_DIR",
                   help="write reports (JSON, PNG, HTML), the exports (gonio JSON, Mitsuba XML, glTF, OpenPBR) and the table here")
    p.add_argument("--no-png", action="store_true", help="JSON reports only (faster)")
    p.add_argument("--no-refit", action="store_true",
                   help="glTF and OpenPBR exports keep the values mapped from the fit, not re-fitted to the data (about 2 s less per fit)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    return p


def _fixed(items):
    out = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--fixed {it!r}: expected NAME=VALUE")
        k, v = it.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def _targets(target: str) -> list:
    from ..measured import is_measured_file

    t = Path(target)
    if not t.exists():
        raise FileNotFoundError(f"{t}: no such file or folder")
    files = sorted(p for p in t.iterdir() if is_measured_file(p)) if t.is_dir() else [t]
    if not files:
        raise ValueError(f"{t}: no .bsdf or .binary files")
    return files


def _check_args(args, F) -> Path | None:
    """Every argument checked before any work; returns the report folder or None."""
    for m in args.model:
        F._decls(m)  # unknown model: one clear error before any work
    for name in ("samples", "starts"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be at least 1, got {getattr(args, name)}")
    out = Path(args.output) if args.output else None
    if out and out.exists() and not out.is_dir():
        raise ValueError(f"-o/--output '{out}': exists and is not a folder")
    return out


def _fit_all(args, F, files, fixed, out) -> list:
    if len(files) == 1 and len(args.model) == 1 and args.scheduler is None:
        r = F.fit(files[0], model=args.model[0], metric=args.metric, lobes=args.lobes, fixed=fixed,
                  starts=args.starts, samples=args.samples, progress=True)
        d = r.to_dict()
        if out:
            d["exports"] = r.save(out, html=not args.no_png, png=not args.no_png, refit=not args.no_refit)["exports"]
        return [d]
    return F.fit_many(files, args.model, metric=args.metric, lobes=args.lobes, starts=args.starts,
                      samples=args.samples, fixed=fixed, report_dir=out, workers=args.workers,
                      scheduler=args.scheduler, progress=True, png=not args.no_png, refit=not args.no_refit)


def _print(results: list, metric: str, F) -> None:
    for r in results:
        if "failed" in r:
            print(f"{Path(r['target']).name:<32} {r['model']:<16} FAILED: {r['failed']}")
            continue
        e = r["error"]
        print(f"{Path(r['target']).name:<32} {r['model']:<16} rms {e['rms']:.4g}  log {e['log']:.4g}  cbrt {e['cbrt']:.4g}"
              f"  (Lambert {r['lambert_error'][metric]:.4g})  {r['time']:.1f} s")
        if len(results) == 1:
            print(json.dumps(r["params"], indent=2))
            for path in r.get("exports", []):
                print(f"  wrote {path}")
    if len(results) > 1:
        print()
        print(F.table(results, metric))


def run(args) -> int:
    import importlib

    F = importlib.import_module("gonio.fit")  # the module (gonio.fit is also the function)
    files = _targets(args.target)
    out = _check_args(args, F)
    fixed = _fixed(args.fixed)
    if out:
        from .._atomic import building_folder

        out.parent.mkdir(parents=True, exist_ok=True)
        # the report folder is built aside and moved into place whole: a full disk or Ctrl-C leaves none
        with building_folder(out) as tmp:
            results = _fit_all(args, F, files, fixed, Path(tmp))
            _moved(results, tmp, out)
            F._atomic_text(Path(tmp) / "table.md", F.table(results, args.metric) + "\n")
            F._atomic_text(Path(tmp) / "results.json", json.dumps(results, indent=2, default=F._json_default))
    else:
        results = _fit_all(args, F, files, fixed, None)
    if args.json:
        print(json.dumps(results, indent=2, default=F._json_default))
    else:
        _print(results, args.metric, F)
    return 0 if all("failed" not in r for r in results) else 1


def _moved(results: list, tmp: str, out: Path) -> None:
    """The results' file paths as they will be once the folder built in `tmp` is `out`."""
    def moved(p):
        return os.fspath(out / os.path.relpath(p, tmp))

    for r in results:
        if "report" in r:
            r["report"] = moved(r["report"])
        if "exports" in r:
            r["exports"] = [moved(p) for p in r["exports"]]
