"""The report as a web page: ``index.html`` beside ``README.md``, opened from the file system.

``README.md`` is the report's source; :func:`render` turns it into one HTML
page with markdown-it-py (CommonMark with GitHub's tables, the raw HTML of the
report's ``<details>`` blocks passed through) and its headings given GitHub's
anchors (``mdit_py_plugins.anchors``, whose slug is GitHub's), so a link
that works on GitHub works in the page.  Images and tables stay relative
links to the files beside it: the page needs no server, and its GIFs play
as a browser plays them.  :func:`missing_targets` lists what a page links
to and does not have, for the tests and for ``docs/report_screenshots.py``,
which opens the page in headless Chromium.
"""

from __future__ import annotations

import html
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

__all__ = ["LOAD_CHECK", "STYLE", "missing_targets", "render", "write_page"]

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.5; color: #1f2328; }
img { max-width: 100%; height: auto; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; display: block; overflow-x: auto; }
th, td { border: 1px solid #d0d7de; padding: 0.25rem 0.5rem; vertical-align: top; }
th { background: #f6f8fa; }
code { background: #f6f8fa; padding: 0.1rem 0.3rem; border-radius: 4px; font-size: 0.85em; }
details { border: 1px solid #d0d7de; border-radius: 6px; padding: 0.5rem 1rem; margin: 1rem 0; }
summary { cursor: pointer; font-weight: 600; }
"""
"""The page's style sheet: GitHub's look, wide tables scrolling inside their box."""

LOAD_CHECK = """
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var loaded = images.filter(function (image) { return image.complete && image.naturalWidth > 0; });
  document.documentElement.setAttribute("data-images", String(images.length));
  document.documentElement.setAttribute("data-images-loaded", String(loaded.length));
});
"""
"""Once the page has loaded, it writes how many of its images the browser drew on its ``<html>``
element (``data-images``, ``data-images-loaded``): what ``docs/report_screenshots.py`` reads from a
headless browser's DOM."""


def render(markdown: str, title: str = "pvcell verification report") -> str:
    """The HTML page of ``markdown`` (module doc)."""
    from markdown_it import MarkdownIt
    from mdit_py_plugins.anchors import anchors_plugin

    parser = MarkdownIt("commonmark", {"html": True}).enable("table").use(anchors_plugin, max_level=3)
    body = parser.render(markdown)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n<script>{LOAD_CHECK}</script>\n</head>\n<body>\n{body}</body>\n</html>\n")


def write_page(readme: Path) -> Path:
    """Write ``index.html`` beside ``readme`` (a report's ``README.md``); return its path."""
    page = Path(readme).with_name("index.html")
    page.write_text(render(Path(readme).read_text()), encoding="utf-8")
    return page


class _Targets(HTMLParser):
    """The ``src`` of every image and the ``href`` of every link, and the page's anchors."""

    def __init__(self) -> None:
        super().__init__()
        self.sources: list[str] = []
        self.links: list[str] = []
        self.anchors: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if values.get("id"):
            self.anchors.add(values["id"])
        if tag == "img" and values.get("src"):
            self.sources.append(values["src"])
        elif tag == "a" and values.get("href"):
            self.links.append(values["href"])


def missing_targets(page: Path) -> tuple[list[str], int]:
    """What ``page`` links to and does not have: files beside it that are absent or empty, and
    ``#anchors`` that no element carries; with the number of targets checked.  Links to other
    sites are not followed (a report links to none)."""
    page = Path(page)
    parser = _Targets()
    parser.feed(page.read_text(encoding="utf-8"))
    missing, checked = [], 0
    for target in parser.sources + parser.links:
        parts = urlparse(target)
        if parts.scheme or parts.netloc:
            continue
        checked += 1
        if not parts.path:
            if unquote(parts.fragment) not in parser.anchors:
                missing.append(target)
            continue
        path = page.parent / unquote(parts.path)
        if not path.is_file() or path.stat().st_size == 0:
            missing.append(target)
    return missing, checked
