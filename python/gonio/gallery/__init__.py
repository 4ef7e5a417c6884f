"""The gallery of `gonio demo` and the README's figures: code that draws
pictures about gonio, not part of its API.

- demo.py: `build(out)` writes the gallery (index.html and a page per topic);
- pages.py: the pages, one function per topic of the lecture;
- core.py: pages, the task list run under a progress bar, the HTML;
- readme_figures.py: the README's BSSRDF, microsurface and BTF pictures
  (`python -m gonio.gallery.readme_figures docs/`).
"""

from .demo import QUALITY, build, facts

__all__ = ["QUALITY", "build", "facts"]
