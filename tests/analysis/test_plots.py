"""plot() of the analysis results, and no pyplot backend switch in library code."""

import pathlib
import re
import subprocess
import sys

import numpy as np

from analysis.bifurcation import BifurcationDiagram, bifurcation_diagram
from analysis.poincare import PoincareSection, orbit, poincare_section
from dwo_env import OscillatorParams

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAPER = OscillatorParams()


def test_bifurcation_diagram_plot_draws_its_points():
    from matplotlib.axes import Axes

    d = bifurcation_diagram(PAPER, "mu", np.array([0.05, 0.1, 0.24]), x0=0.45, v0=0.1,
                            transient_periods=20, periods=8, steps_per_period=100)
    assert isinstance(d, BifurcationDiagram)
    ax = d.plot(last=5)
    assert isinstance(ax, Axes)
    points, x_max, x_min = ax.get_lines()
    m, x = d.points(last=5)
    np.testing.assert_array_equal(points.get_xdata(), m)
    np.testing.assert_array_equal(points.get_ydata(), x)
    np.testing.assert_array_equal(x_max.get_ydata(), d.x_max)
    np.testing.assert_array_equal(x_min.get_ydata(), d.x_min)
    assert ax.get_xlabel() == "mu"
    # into given axes, without the envelope
    fig_ax = d.plot(ax=ax.figure.add_subplot(2, 1, 2), envelope=False, color="C1")
    assert fig_ax is not ax and len(fig_ax.get_lines()) == 1


def test_poincare_section_plot_and_unpacking():
    sec = poincare_section(PAPER, 0.45, 0.1, 10, 30, steps_per_period=100)
    assert isinstance(sec, PoincareSection)
    x, v = sec  # still a pair
    np.testing.assert_array_equal(x, sec.x)
    ax = sec.plot()
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), x)
    np.testing.assert_array_equal(line.get_ydata(), v)
    o = orbit(PAPER, 0.45, 0.1, 5, 2, steps_per_period=100)
    (line,) = o.plot().get_lines()
    np.testing.assert_array_equal(line.get_xdata(), o.x)


def test_plots_do_not_import_pyplot():
    code = ("import sys, numpy as np\n"
            "from analysis.poincare import poincare_section\n"
            "from dwo_env import OscillatorParams\n"
            "ax = poincare_section(OscillatorParams(), 0.45, 0.1, 2, 5, steps_per_period=50).plot()\n"
            "ax.figure.savefig(sys.argv[1])\n"
            "print('matplotlib.pyplot' in sys.modules)\n")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        png = pathlib.Path(tmp) / "s.png"
        out = subprocess.run([sys.executable, "-c", code, str(png)], capture_output=True, text=True,
                             timeout=300, cwd=ROOT)
        assert out.returncode == 0, out.stderr[-2000:]
        assert out.stdout.strip() == "False" and png.stat().st_size > 1000


def test_no_backend_switch_in_library_code():
    offenders = []
    for pkg in ("dwo_env", "analysis", "agents"):
        for f in (ROOT / pkg).rglob("*.py"):
            if re.search(r"matplotlib\.use\(", f.read_text()):
                offenders.append(str(f.relative_to(ROOT)))
    assert offenders == []
