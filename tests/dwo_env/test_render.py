"""render(): frames (shape, dtype, content), the force in the title, no pyplot for rgb_array."""

import subprocess
import sys

import gymnasium as gym
import numpy as np

import dwo_env  # noqa: F401
from dwo_env.env import DoubleWellEnv
from dwo_env.render import PhasePlaneRenderer


def _frame(options, action=None, **kw):
    env = DoubleWellEnv(render_mode="rgb_array", **kw)
    env.reset(seed=0, options=options)
    if action is not None:
        env.step(np.array([action], np.float32))
    return env.render()


def test_frame_shape_dtype_and_state_dependence():
    a = _frame({"x0": 0.8, "v0": 0.0})
    b = _frame({"x0": -0.8, "v0": 0.3})
    assert a.shape == (320, 320, 3) and a.dtype == np.uint8
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, _frame({"x0": 0.8, "v0": 0.0}))  # deterministic


def test_title_shows_the_applied_force():
    # same state, t and trail drawn after one step from the same start; only u differs
    env1 = DoubleWellEnv(render_mode="rgb_array")
    env2 = DoubleWellEnv(render_mode="rgb_array")
    for env in (env1, env2):
        env.reset(options={"x0": 0.8, "v0": 0.0})
    env1.step(np.array([0.5], np.float32))
    env2.step(np.array([0.5], np.float32))
    np.testing.assert_array_equal(env1.render(), env2.render())
    env2._u = -0.05  # what the title prints (the step's info["u"])
    f1, f2 = env1.render(), env2.render()
    rows = np.flatnonzero((f1 != f2).any(axis=(1, 2)))
    assert rows.size > 0 and rows.max() < 40  # only the title band at the top differs


def test_axis_labels_inside_the_frame():
    r = PhasePlaneRenderer()
    r.draw(DoubleWellEnv().params, [0.5, 0.6], [0.0, 0.1], 0.0, 0.0)
    renderer = r.fig.canvas.get_renderer()
    for label in (r.ax.yaxis.label, r.ax.xaxis.label):
        box = label.get_window_extent(renderer)
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= 320 and box.y1 <= 320
    for tick in r.ax.get_yticklabels():
        assert tick.get_window_extent(renderer).x0 >= 0


def test_randomized_params_redraw_the_separatrix():
    env = gym.make("DoubleWell-v0", render_mode="rgb_array", randomize={"q": (2.3, 4.0)})
    env.reset(seed=0, options={"x0": 0.5, "v0": 0.0})
    f1, q1 = env.render(), env.unwrapped.params.q
    env.reset(seed=1, options={"x0": 0.5, "v0": 0.0})
    f2, q2 = env.render(), env.unwrapped.params.q
    assert q1 != q2 and not np.array_equal(f1, f2)


def test_rgb_array_render_does_not_touch_pyplot():
    code = ("import numpy as np, sys, gymnasium as gym, dwo_env\n"
            "env = gym.make('DoubleWell-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
            "env.step(np.zeros(1, np.float32)); img = env.render()\n"
            "assert img.shape == (320, 320, 3)\n"
            "print('matplotlib.pyplot' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "False"
