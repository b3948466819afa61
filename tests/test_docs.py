"""The docs site builds with warnings as errors (skipped without mkdocs: pip install -e .[docs])."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    pytest.importorskip("mkdocstrings")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    site = tmp_path / "site"
    assert (site / "api" / "agents" / "index.html").exists()
    assert "stratified_bootstrap" in (site / "api" / "agents" / "index.html").read_text()
    assert (site / "figures" / "fig5.png").exists()  # figures/ published by docs/_hooks/figures.py
