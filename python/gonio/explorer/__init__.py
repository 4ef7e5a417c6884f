"""gonio's explorer: every BSDF live in the browser.

`gonio explore` starts a local web server (FastAPI + uvicorn) whose page
plots the BSDFs of `gonio.models()` (and measured files) with the same
evaluation code as the rest of gonio. The server evaluates; the page (plain
JavaScript + SVG / canvas, served from this package, no CDN) draws.

    from gonio.explorer import create_app, Limits
    app = create_app(data_dir="measured/", limits=Limits())
"""

__all__ = ["create_app", "Limits"]


def __getattr__(name):
    # Imported on use, so that `gonio --help` does not load the web stack.
    if name == "create_app":
        from .app import create_app

        return create_app
    if name == "Limits":
        from .limits import Limits

        return Limits
    raise AttributeError(name)
