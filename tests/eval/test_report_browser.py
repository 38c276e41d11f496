"""The HTML report in a real browser: headless Chromium screenshots it, and the screenshot shows the page.

Where no Chromium is installed this skips with the reason, except under CI (``CI=true``),
where it fails: .ci/run installs Debian's chromium, so a missing browser must not pass quietly.
"""

from __future__ import annotations

import base64
import re
import subprocess

import numpy as np
from PIL import Image

from mcdf import testing


def screenshot(page, out, tmp_path, size=(1200, 900)) -> np.ndarray:
    command = [testing.chromium("the report test"), "--headless", "--no-sandbox", "--disable-gpu",
               "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
               f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={out}", f"--window-size={size[0]},{size[1]}",
               page.resolve().as_uri()]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert out.is_file(), f"chromium wrote no screenshot (exit {done.returncode}): {done.stderr[-2000:]}"
    return np.asarray(Image.open(out).convert("RGB"))


def test_report_is_self_contained(small_run):
    _, out, _ = small_run
    text = (out / "report.html").read_text()
    sources = re.findall(r"src='([^']*)'", text)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "http://" not in text and "https://" not in text.replace("https://download.pytorch.org", "")
    for uri in sources[:20]:
        assert base64.b64decode(uri.split(",", 1)[1]).startswith(b"\x89PNG\r\n\x1a\n")
    for needle in ("Table 1:", "Table 2:", "Table 3:", "ring", "face", "FLIP"):
        assert needle in text, needle


def test_report_screenshot_in_headless_chromium(small_run, tmp_path):
    _, out, _ = small_run
    shot = screenshot(out / "report.html", tmp_path / "report.png", tmp_path)
    assert shot.shape == (900, 1200, 3)
    colours, counts = np.unique(shot.reshape(-1, 3), axis=0, return_counts=True)
    assert len(colours) > 1, "the screenshot is all one colour"
    # it shows the page: its own background (#fafafa, not a browser error page's white) covers
    # the most pixels, with dark text on it and the tables' and tiles' colours
    assert tuple(colours[counts.argmax()]) == (250, 250, 250)
    grey = shot.mean(axis=2)
    assert (grey < 80).mean() > 0.002, "no text"
    top = shot[:120]
    assert (top.mean(axis=2) < 80).any(), "no heading at the top of the page"
    assert len(colours) > 50, "no pictures or anti-aliased text"


def test_a_blank_page_fails_the_same_checks(tmp_path):
    """The checks above can fail: an empty page is one colour."""
    page = tmp_path / "blank.html"
    page.write_text("<!doctype html><html><body style='background:#fafafa'></body></html>")
    shot = screenshot(page, tmp_path / "blank.png", tmp_path)
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) == 1
