"""The gallery machinery of `gonio demo`: pages of figures with measured
captions, a task list run under a progress bar, and the HTML it writes
(each file written to a temporary name, then renamed)."""

from __future__ import annotations

import html
import os
import traceback
from dataclasses import dataclass, field

from .. import _plotbase as pb
from .._atomic import write_text


class Missing(Exception):
    """A figure that cannot be drawn in this build (a model not registered yet): a note, not a failure."""


@dataclass
class Page:
    slug: str
    title: str
    intro: str
    items: list = field(default_factory=list)  # ("fig", file, caption) | ("note", text) | ("table", head, rows) | ("text", html)

    @property
    def file(self) -> str:
        return f"{self.slug}.html"


def have(name: str) -> bool:
    import gonio

    return any(m["name"] == name for m in gonio.models())


def need(*names: str):
    """Raise Missing unless every model is registered."""
    gone = [n for n in names if not have(n)]
    if gone:
        raise Missing(f"model{'s' if len(gone) > 1 else ''} {', '.join(repr(n) for n in gone)} "
                      f"not registered in this build: the figure appears once {'they are' if len(gone) > 1 else 'it is'} merged")


def load(d):
    """gonio.load, with an unknown model turned into Missing."""
    import gonio

    need(d["type"])
    return pb.as_bsdf(gonio.load(d))


class Gallery:
    def __init__(self, out: str, q: dict, quality: str):
        self.out, self.q, self.quality = out, q, quality
        self.pages: list[Page] = []
        self.tasks: list = []
        self.failures: list[str] = []

    def page(self, slug, title, intro) -> Page:
        p = Page(slug, title, intro)
        self.pages.append(p)
        return p

    def figure(self, page: Page, name: str, fn):
        """Queue a figure: fn() returns (matplotlib Figure, caption HTML). Its slot on the page is kept in order."""
        slot = len(page.items)
        page.items.append(None)
        self.tasks.append((page, slot, name, fn))

    def note(self, page: Page, text: str):
        page.items.append(("note", text))

    def table(self, page: Page, head, rows):
        page.items.append(("table", head, rows))

    def later(self, page: Page, name: str, fn):
        """Queue a task that returns a list of page items (tables, notes) instead of a figure."""
        slot = len(page.items)
        page.items.append(None)
        self.tasks.append((page, slot, name, ("items", fn)))

    def size(self, w, h):
        s = self.q["scale"]
        return int(w * s), int(h * s)

    def run(self, progress: bool):
        from tqdm import tqdm

        bar = tqdm(self.tasks, desc="gonio demo", unit="fig", disable=not progress, leave=True)
        for page, slot, name, fn in bar:
            bar.set_postfix_str(f"{page.slug}/{name}"[:40])
            try:
                if isinstance(fn, tuple):
                    page.items[slot] = ("items", fn[1]())
                    continue
                fig, caption = fn()
            except Missing as e:
                page.items[slot] = ("note", str(e))
            except Exception as e:  # a bug: the gallery still gets written, the failure is reported
                self.failures.append(f"{page.slug}/{name}: {type(e).__name__}: {e}")
                page.items[slot] = ("note", f"this figure failed: {type(e).__name__}: {e}")
                if os.environ.get("GONIO_DEBUG"):
                    traceback.print_exc()
            else:
                # outside the figure's own failures: a full disk stops the gallery, it is not a note
                pb.save(fig, os.path.join(self.out, "img", f"{page.slug}-{name}.png"))
                page.items[slot] = ("fig", f"img/{page.slug}-{name}.png", caption)
            finally:
                pb.close_all()

    # ------------------------------------------------------------ HTML
    def write(self, facts, seconds: float):
        import gonio

        for p in self.pages:
            _write(os.path.join(self.out, p.file), self._html(p))
        rows = "".join(f"<tr><td>{_e(s)}</td><td>{_e(f)}</td></tr>" for s, f in facts)
        cards = "".join(f'<li><a href="{p.file}">{_e(p.title)}</a><br><span>{p.intro}</span></li>' for p in self.pages)
        models = ", ".join(m["name"] for m in gonio.models())
        body = (f"<p>The lecture on light reflection at surfaces, drawn by gonio {gonio.__version__}. Every caption "
                f"carries figures gonio measured while drawing (quality '{self.quality}', {seconds:.0f} s). "
                f"Models in this build: {_e(models)}.</p><ol class='toc'>{cards}</ol>"
                f"<h2>The lecture's facts, measured</h2><table><tr><th>statement</th><th>gonio measures</th></tr>{rows}</table>")
        _write(os.path.join(self.out, "index.html"), _doc("gonio: the lecture gallery", self._nav(None), body))

    def _nav(self, cur):
        links = ['<a href="index.html">index</a>'] + [
            f'<a href="{p.file}"{" class=cur" if p is cur else ""}>{_e(p.title)}</a>' for p in self.pages]
        return "<nav>" + " · ".join(links) + "</nav>"

    def _html(self, p: Page) -> str:
        parts = [f"<p class=intro>{p.intro}</p>"]
        for it in p.items:
            parts.append(_item(it))
        i = self.pages.index(p)
        nxt = self.pages[i + 1] if i + 1 < len(self.pages) else None
        if nxt:
            parts.append(f'<p class=next>next: <a href="{nxt.file}">{_e(nxt.title)}</a></p>')
        return _doc(p.title, self._nav(p), "".join(parts))


def _item(it) -> str:
    if it is None:
        return ""
    kind = it[0]
    if kind == "fig":
        return f'<figure><a href="{it[1]}"><img src="{it[1]}" alt="{_e(_strip(it[2]))[:200]}"></a><figcaption>{it[2]}</figcaption></figure>'
    if kind == "note":
        return f"<p class=note>{_e(it[1])}</p>"
    if kind == "table":
        head = "".join(f"<th>{_e(h)}</th>" for h in it[1])
        rows = "".join("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>" for r in it[2])
        return f"<table><tr>{head}</tr>{rows}</table>"
    if kind == "text":
        return it[1]
    if kind == "items":
        return "".join(_item(x) for x in it[1])
    raise ValueError(f"unknown page item {kind!r}")


def _strip(s: str) -> str:
    import re

    return re.sub(r"<[^>]+>", "", s)


def _e(s) -> str:
    return html.escape(str(s), quote=True)


CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222;line-height:1.45}
nav{font-size:.85em;margin-bottom:1em;border-bottom:1px solid #ddd;padding-bottom:.5em}nav a.cur{font-weight:bold}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:.9em;color:#333}
.note{background:#fff6dd;border-left:4px solid #e0b040;padding:.4em .8em;font-size:.9em}
table{border-collapse:collapse;font-size:.85em;margin:.8em 0}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}
.toc li{margin:.5em 0}.toc span{font-size:.85em;color:#555}.intro{font-size:1.02em}.fail{color:#b00;font-weight:bold}"""


def _doc(title, nav, body) -> str:
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{_e(title)}</title>"
            f"<meta name=viewport content='width=device-width,initial-scale=1'><style>{CSS}</style></head>"
            f"<body>{nav}<h1>{_e(title)}</h1>{body}</body></html>\n")


def _write(path: str, text: str):
    write_text(path, text)
