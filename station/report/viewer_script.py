"""The report page's JavaScript, read from the package's `js/` files when a page is built.

The scripts are real `.js` files (package data) so that editors, linters and `node
--check` (run by .ci/run) read them as JavaScript; the page inlines them, so it stays one
self-contained file that loads nothing.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

SCRIPTS = ("error_capture.js", "viewer.js")


@cache
def script(name: str) -> str:
    """The text of js/<name>, safe to inline in a <script> element."""
    if name not in SCRIPTS:
        raise ValueError(f"no report script {name!r}; the scripts are {SCRIPTS}")
    text = (resources.files("station.report") / "js" / name).read_text(encoding="utf-8")
    lowered = text.lower()
    for bad in ("</script", "<script", "<!--"):  # end, or change how HTML parses, the element
        if bad in lowered:
            raise ValueError(f"js/{name} contains {bad!r}, which cannot be inlined")
    return text
