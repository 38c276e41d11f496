"""Fixtures shared by the renderer tests."""

import os

import pytest

from mcdf.plugins import render_gl


@pytest.fixture(scope="module")
def gl():
    """The process's GL context. Skips with the reason where none can be made, except under CI
    (``CI=true``), where it fails: a broken OSMesa install must never pass quietly."""
    reason = render_gl.gl_unavailable_reason()
    if reason is not None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI must have a GL context for the gl renderer: {reason}")
        pytest.skip(f"no GL context here: {reason}")
    return render_gl.get_context()
