"""Open the report's page in headless Chromium: are its images drawn, and what does a reader see?

Usage::

    python docs/report_screenshots.py [REPORT_DIR] [OUT_DIR]

``REPORT_DIR`` (default ``report``) holds ``index.html`` (``pvcell report`` writes it beside
``README.md``, :mod:`comparisons.webpage`).  The script asks Chromium (Debian's ``chromium``
package) for the page's DOM after it has loaded and reads the count of images the browser drew
(the page's own ``data-images-loaded``), then takes two screenshots into ``OUT_DIR`` (default
``REPORT_DIR``): the front page, and the Fig. 9 section scrolled to by its anchor (the page in a
frame: headless Chromium draws a page opened at an anchor blank).  It exits 1 if
an image was not drawn and 2, with one line, when it cannot run (no Chromium, no page).  It needs no
server: the page opens from the file system.  Not part of the test suite (the suite checks every
target of the page exists, ``tests/comparisons/test_report.py``); this checks a real browser draws them.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SECTION = "cell-in-the-channel-paper-section-4-fig-9"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=20000"]


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return name
    raise SystemExit("report_screenshots: no Chromium on PATH (apt-get install chromium)")


def main(report: Path, out: Path) -> int:
    page = (report / "index.html").resolve()
    if not page.is_file():
        print(f"report_screenshots: {page} does not exist (run pvcell report first)", file=sys.stderr)
        return 2
    browser, url = chromium(), page.as_uri()
    dom = subprocess.run([browser, *FLAGS, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'data-images="(\d+)" data-images-loaded="(\d+)"', dom)
    if found is None:
        print("report_screenshots: the page did not report its images (did its load event run?)", file=sys.stderr)
        return 2
    total, loaded = map(int, found.groups())
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        # Headless Chromium draws a page scrolled to its #anchor blank; the same page in a frame
        # scrolls as a browser does.
        framed = Path(scratch) / "section.html"
        framed.write_text(f'<!DOCTYPE html><html><body style="margin:0"><iframe src="{url}#{SECTION}" '
                          'style="border:0;width:1280px;height:1600px"></iframe></body></html>')
        for name, target, height in (("front_page", url, 2400), ("section", framed.as_uri(), 1600)):
            shot = out / f"screenshot_{name}.png"
            subprocess.run([browser, *FLAGS, f"--screenshot={shot}", f"--window-size=1280,{height}", target],
                           capture_output=True, timeout=120, check=True)
            print(f"{shot}: {shot.stat().st_size} bytes")
    print(f"{loaded} of {total} images drawn by {browser}")
    return 0 if loaded == total and total > 0 else 1


if __name__ == "__main__":
    args = sys.argv[1:]
    report = Path(args[0]) if args else Path("report")
    sys.exit(main(report, Path(args[1]) if len(args) > 1 else report))
