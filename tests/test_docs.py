"""The documentation site builds with warnings as errors, every page's examples run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
def test_the_site_builds_strictly_with_its_examples_run(tmp_path: Path) -> None:
    """mkdocs --strict: a broken link, a docstring griffe cannot read or an example that
    fails or prints what its page does not say stops the build."""
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site),
         "--config-file", str(ROOT / "mkdocs.yml")],
        capture_output=True, text=True, timeout=900,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    page = (site / "guide" / "operating-points" / "index.html").read_text()
    assert "smismo: error: operating point unreachable" in page  # the command's own output
    assert "natural_frequency" in page
    api = (site / "api" / "index.html").read_text()
    assert 'id="smismo.find_operating_point"' in api and "__getattr__" not in api
    assert not (site / "hooks").exists()
    tutorial = (site / "tutorial" / "index.html").read_text()  # config to PLC block, run
    assert "smismo_controller.st" in tutorial and "file:" in tutorial
