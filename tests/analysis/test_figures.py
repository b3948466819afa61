"""The figure scripts run (quick mode) and write their PNGs and CSVs."""

import numpy as np

from analysis.figures import fig5, fig6


def test_fig5_quick(tmp_path, capsys):
    assert fig5.main(["--out", str(tmp_path), "--quick"]) == 0
    for name in ("fig5.png", "fig5.csv", "fig5_bifurcation.csv", "fig5_windows.csv"):
        assert (tmp_path / name).stat().st_size > 0
    data = np.loadtxt(tmp_path / "fig5.csv", delimiter=",", skiprows=1)
    assert data.shape == (21, 5)
    assert "paper" in capsys.readouterr().out


def test_fig5_windows_helper():
    mu = np.round(np.arange(10) * 0.1, 10)
    lam = np.array([-1, 1, 1, -1, 1, -1, -1, 1, 1, 1.0])
    assert fig5.windows(mu, lam) == [(0.1, 0.2, 2), (0.4, 0.4, 1), (0.7, 0.9, 3)]
    assert fig5.merged_windows(mu, lam, gap=0.25) == [(0.1, 0.4), (0.7, 0.9)]


def test_fig6_quick(tmp_path):
    assert fig6.main(["--out", str(tmp_path), "--quick"]) == 0
    for name in ("fig6.png", "fig6_orbits.csv", "fig6_poincare.csv", "fig6_points.csv"):
        assert (tmp_path / name).stat().st_size > 0
    pts = (tmp_path / "fig6_points.csv").read_text().splitlines()
    assert len(pts) == 3
