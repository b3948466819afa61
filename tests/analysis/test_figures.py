"""The figure scripts run (quick mode) and write PNGs and CSVs whose numbers match the paper and the docs."""

import numpy as np
import pytest

from analysis.figures import fig5, fig6


def test_fig5_quick(tmp_path, capsys):
    """The quick Fig. 5 sweep (mu step 0.025, 50 + 200 periods) has the paper's signs: lambda_1 < 0
    below the Melnikov amplitude mu_c = 0.0995 (no chaos possible), lambda_1 > 0 inside both of
    the paper's chaotic windows [0.23, 0.27] and [0.33, 0.38] (at mu = 0.25 and 0.35: inside
    the windows found here as well, docs/diagnostics.md)."""
    from dwo_env.melnikov import critical_amplitude

    assert fig5.main(["--out", str(tmp_path), "--quick"]) == 0
    for name in ("fig5.png", "fig5.csv", "fig5_bifurcation.csv", "fig5_windows.csv"):
        assert (tmp_path / name).stat().st_size > 0
    data = np.loadtxt(tmp_path / "fig5.csv", delimiter=",", skiprows=1)
    mu, lam = data[:, 0], data[:, 1]
    np.testing.assert_allclose(mu, np.linspace(0, 0.5, 21), atol=1e-12)
    mu_c = critical_amplitude(fig5.PARAMS)
    assert mu_c == pytest.approx(0.0995012, rel=1e-6)  # the docs' value (docs/melnikov.md)
    assert np.all(lam[mu < mu_c] < 0), lam[mu < mu_c]
    for m in (0.25, 0.35):
        assert lam[np.argmin(np.abs(mu - m))] > 0.02, (m, lam)
    assert "paper" in capsys.readouterr().out


def test_fig5_windows_helper():
    mu = np.round(np.arange(10) * 0.1, 10)
    lam = np.array([-1, 1, 1, -1, 1, -1, -1, 1, 1, 1.0])
    assert fig5.windows(mu, lam) == [(0.1, 0.2, 2), (0.4, 0.4, 1), (0.7, 0.9, 3)]
    assert fig5.merged_windows(mu, lam, gap=0.25) == [(0.1, 0.4), (0.7, 0.9)]


def test_fig6_quick(tmp_path):
    """Fig. 6's trial points against the paper and the docs: mu_c(omega = 1.1) = 0.0995012;
    mu = 0.05 (below it) regular, lambda_1 = -0.1110 (docs/diagnostics.md) and K ~ 0; mu = 0.24
    (above it) chaotic, lambda_1 > 0 and K ~ 1."""
    assert fig6.main(["--out", str(tmp_path), "--quick"]) == 0
    for name in ("fig6.png", "fig6_orbits.csv", "fig6_poincare.csv", "fig6_points.csv"):
        assert (tmp_path / name).stat().st_size > 0
    pts = np.genfromtxt(tmp_path / "fig6_points.csv", delimiter=",", names=True)
    assert list(pts["mu"]) == [0.05, 0.24]
    np.testing.assert_allclose(pts["mu_c"], 0.0995012, rtol=1e-6)
    np.testing.assert_allclose(pts["mu_over_alpha"], [0.5, 2.4])
    regular, chaotic = pts[0], pts[1]
    assert regular["lambda1"] == pytest.approx(-0.1110, abs=0.005) and regular["K_01"] < 0.1
    assert chaotic["lambda1"] > 0.05 and chaotic["K_01"] > 0.8
    # the Melnikov curve (Fig. 6a) passes through mu_c/alpha at the dashed omega = 1.1
    w, r = np.loadtxt(tmp_path / "fig6a_melnikov.csv", delimiter=",", skiprows=1).T
    assert np.interp(1.1, w, r) == pytest.approx(0.995012, rel=1e-3)


def test_fig4_reduced_run_writes_its_files(tmp_path, monkeypatch, capsys):
    # fig4 has no quick mode (the full run takes over a minute here): the same main() on three
    # q values of the Fig. 4f axis instead of 396 (Fig. 4a-e unchanged)
    from analysis.figures import fig4
    from dwo_env.melnikov import critical_amplitude

    monkeypatch.setattr(fig4, "Q_F", np.array([2.5, 3.0, 4.0]))
    assert fig4.main(["--out", str(tmp_path)]) == 0
    for name in ("fig4.png", "fig4_ad.png", "fig4_e.png", "fig4_f.png", "fig4_ad.csv", "fig4_e.csv",
                 "fig4_f.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    ad = np.loadtxt(tmp_path / "fig4_ad.csv", delimiter=",", skiprows=1)
    assert ad.shape == (4 * 4 * 500, 4)
    for q, p, w, mu in ad[::997]:  # the saved numbers are mu_c/alpha at (q, p, omega)
        assert mu == critical_amplitude(fig4.params(q, p), w)
    f = np.loadtxt(tmp_path / "fig4_f.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(f[:, 0], [2.5, 3.0, 4.0])
    # the least-squares slope lies between the exact local slopes at p = 0 and p = 2
    kappa, d0, d2 = f[:, 1], f[:, 3], f[:, 5]
    assert np.all((np.minimum(d0, d2) < kappa) & (kappa < np.maximum(d0, d2)))
    out = capsys.readouterr().out
    assert "exactly omega-independent" in out and "wrote" in out


@pytest.mark.parametrize("q", [2.5, 3.0, 4.0, 6.0])
def test_fig4_kappa_local_is_the_derivative_in_p(q):
    from analysis.figures import fig4
    from dwo_env.melnikov import log_critical_amplitude

    h = 1e-4
    for p in (0.3, 1.0, 1.7):
        fd = (log_critical_amplitude(fig4.params(q, p + h)) - log_critical_amplitude(fig4.params(q, p - h))) / (2 * h)
        assert float(fig4.kappa_local(q, p)) == pytest.approx(fd, rel=1e-6)
    # omega-independent (I1 does not depend on p)
    slopes = [fig4.kappa_fit(q, w)[0] for w in (0.3, 1.0, 2.0)]
    assert np.ptp(slopes) < 1e-12


def test_fig_maps_quick_writes_maps_and_replots_them(tmp_path, monkeypatch, capsys):
    pytest.importorskip("xarray")
    import xarray as xr

    from analysis.figures import fig_maps
    from dwo_env.melnikov import critical_amplitude

    # --quick with still coarser grids (its 30x30 + 16x16 points take a minute on a loaded machine)
    monkeypatch.setattr(fig_maps, "QUICK", dict(n_mu_omega=6, n_p_q=4, transient=20, periods=60))
    fig_maps.main(["--out", str(tmp_path), "--quick", "--no-progress"])
    for name in ("fig_maps_mu_omega.png", "fig_maps_p_q.png", "fig_maps_mu_omega.nc", "fig_maps_p_q.nc"):
        assert (tmp_path / name).stat().st_size > 0, name
    a = xr.load_dataset(tmp_path / "fig_maps_mu_omega.nc")
    b = xr.load_dataset(tmp_path / "fig_maps_p_q.nc")
    assert dict(a.sizes) == {"mu": 6, "omega": 6} and dict(b.sizes) == {"p": 4, "q": 4}
    assert a.attrs["periods"] == 60 and a.attrs["transient_periods"] == 20
    for m in fig_maps.MEASURES:
        assert m in a and m in b
    # the Melnikov ratio is mu/mu_c(omega) of the paper's case
    w = a.omega.values
    np.testing.assert_allclose(a.melnikov_ratio.sel(mu=0.5).values,
                               0.5 / critical_amplitude(fig_maps.PARAMS, omega=w), rtol=1e-12)
    # unforced (mu = 0) the damped oscillator is not chaotic anywhere
    assert np.all(a.lyapunov.sel(mu=0.0).values < 0)
    assert "(mu, omega)" in capsys.readouterr().out
    fig_maps.main(["--out", str(tmp_path), "--replot"])
    assert "(p, q)" in capsys.readouterr().out


def test_figures_main_builds_every_figure_and_honours_only(monkeypatch, tmp_path):
    import importlib

    from analysis.figures import __main__ as figs

    calls = []
    for name in figs.FIGURES:
        mod = importlib.import_module(f"analysis.figures.{name}")
        monkeypatch.setattr(mod, "main", lambda argv, _n=name: calls.append((_n, argv)))
    figs.main(["--out", str(tmp_path)])
    assert [n for n, _ in calls] == ["fig4", "fig5", "fig6", "fig_maps", "fig_orbits"]
    assert dict(calls)["fig_orbits"] == ["--out", str(tmp_path / "orbits")]  # where the repo keeps it
    calls.clear()
    figs.main(["--out", str(tmp_path), "--only", "fig_maps", "fig_orbits", "--quick"])
    assert calls == [("fig_maps", ["--out", str(tmp_path), "--quick"]),
                     ("fig_orbits", ["--out", str(tmp_path / "orbits")])]
    # dwo figures passes --only and --quick through
    from agents.cli import main

    calls.clear()
    main(["figures", "--out", str(tmp_path), "--only", "fig4"])
    assert calls == [("fig4", ["--out", str(tmp_path)])]


def test_fig_orbits_legends_label_each_orbit_and_sit_outside_the_axes(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from analysis.figures import fig_orbits
    from analysis.poincare import poincare_section

    orbits = fig_orbits.catalogue(2)
    section = poincare_section(fig_orbits.PARAMS, 0.45, 0.1, 20, 200)
    seen = {}
    orig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (seen.setdefault("fig", self), orig(self, *a, **k)))
    fig_orbits.plot(orbits, section, tmp_path / "o.png")
    fig = seen["fig"]
    left, right = fig.axes
    labels = [t.get_text() for t in right.get_legend().get_texts()]
    assert len(labels) == len(set(labels)) == sum(o.period <= 2 for o in orbits)  # one entry per orbit
    p1 = [lab for lab in labels if " P1 " in lab]
    assert any("left well" in lab for lab in p1) and any("right well" in lab for lab in p1)
    left_labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert any(lab.startswith("period 1, stable") for lab in left_labels)
    assert any(lab.startswith("period 1, unstable") for lab in left_labels)
    renderer = fig.canvas.get_renderer()
    for ax in (left, right):  # a legend below its axes hides no orbit
        assert ax.get_legend().get_window_extent(renderer).y1 < ax.get_window_extent(renderer).y0
