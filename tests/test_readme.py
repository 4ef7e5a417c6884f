"""The README's Python examples run as written, and print what it says they print."""

import contextlib
import io
import re

from conftest import REPO


def _blocks():
    text = (REPO / "README.md").read_text()
    # ```python blocks run; ```py blocks (which need data the README cannot ship) are shown only.
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_examples_run_and_print_what_they_claim(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = _blocks()
    assert blocks, "the README shows the API"
    for code in blocks:
        lines = code.rstrip("\n").split("\n")
        # Trailing comment lines are the output the block claims to print.
        expected = []
        while lines and lines[-1].startswith("# "):
            expected.insert(0, lines.pop()[2:])
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile("\n".join(lines), "README.md", "exec"), {"__name__": "__readme__"})
        printed = out.getvalue().splitlines()
        for e in expected:
            assert e in printed, f"README claims {e!r}; printed:\n" + "\n".join(printed)
