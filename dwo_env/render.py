"""The phase-plane renderer of [`DoubleWellEnv.render`][dwo_env.env.DoubleWellEnv.render] and of the
SB3 adapter's ``get_images`` ([`DoubleWellSB3VecEnv`][dwo_env.sb3.DoubleWellSB3VecEnv]).

matplotlib is imported inside the methods that draw, so that making an env (which imports this
module) does not load it: only the first frame does.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PhasePlaneRenderer", "TRAIL_LENGTH"]

#: number of past states drawn by render()
TRAIL_LENGTH = 200


class PhasePlaneRenderer:
    """Draws the (x, v) phase-plane frames of [`DoubleWellEnv.render`][dwo_env.env.DoubleWellEnv.render] (also used by the SB3
    adapter's ``get_images``).

    One matplotlib figure is reused: the static part (axes, labels, the separatrix) is drawn
    once per parameter set and kept as a bitmap, each frame restores it and draws only the trail,
    the current state and the title (blitting). ``rgb_array`` frames come from a
    `matplotlib.figure.Figure` with its own Agg canvas, so rendering never switches the
    pyplot backend; ``human=True`` draws into a pyplot window instead.

    Parameters
    ----------
    size : int
        Frame width and height in pixels (320).
    human : bool
        Draw into a pyplot window (``human`` render mode) instead of an off-screen canvas.
    """

    def __init__(self, size: int = 320, human: bool = False):
        dpi = 80
        if human:
            import matplotlib.pyplot as plt  # lazy: matplotlib loads on the first frame, not with the env

            self.fig = plt.figure(figsize=(size / dpi, size / dpi), dpi=dpi)
        else:
            # lazy: matplotlib loads on the first frame, not with the env
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure  # lazy: plotting only (no matplotlib at import)

            self.fig = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
            FigureCanvasAgg(self.fig)
        self.human = human
        self.fig.subplots_adjust(left=0.17, right=0.96, bottom=0.14, top=0.9)
        self.ax = self.fig.add_subplot(111)
        self.ax.set_xlabel("x")
        self.ax.set_ylabel("v")
        (self._sep_hi,) = self.ax.plot([], [], "C0--", lw=0.7)
        (self._sep_lo,) = self.ax.plot([], [], "C0--", lw=0.7)
        (self._line,) = self.ax.plot([], [], "-", color="0.6", lw=0.8, animated=True)
        (self._dot,) = self.ax.plot([], [], "o", color="C3", animated=True)
        self._title = self.ax.set_title(" ", animated=True)
        self._key = None
        self._background = None
        if not human:
            self._glyphs = _Glyphs(self.fig.dpi, fontsize=self._title.get_fontsize())
            # centre of the title, in pixels from the top-left corner (row, column)
            pos = self.ax.transAxes.transform((0.5, 1.0))
            self._title_xy = (int(size - pos[1]) - 13, int(pos[0]))

    def _setup(self, params, lim: float):
        """Draw the static part for ``params`` and axis half-width ``lim``; keep its bitmap."""
        P = params
        if P.is_double_well:
            xx = np.linspace(-1.4 * P.x_max, 1.4 * P.x_max, 400)
            sep = np.sqrt(np.maximum(-2 * P.potential(xx), 0.0))
            self._sep_hi.set_data(xx, sep)
            self._sep_lo.set_data(xx, -sep)
        else:
            self._sep_hi.set_data([], [])
            self._sep_lo.set_data([], [])
        self.ax.set_xlim(-lim, lim)
        self.ax.set_ylim(-lim * 1.2, lim * 1.2)
        self.fig.canvas.draw()
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)
        self._key = (params, lim)

    def draw(self, params, xs, vs, t: float, u: float) -> np.ndarray:
        """The frame (``(size, size, 3)`` uint8) of the trail ``xs, vs`` (the last point is the
        current state) at time ``t`` with applied force ``u``."""
        x = xs[-1]
        if params.is_double_well:
            lim = 1.6 * params.x_max
        else:  # grows in powers of two with the state (rare redraws of the static part)
            lim = 1.6 * 2.0 ** max(0, math.ceil(math.log2(max(1.0, abs(x))))) if math.isfinite(x) else 1.6
        if self._key != (params, lim):
            self._setup(params, lim)
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        self._line.set_data(xs, vs)
        self._dot.set_data([x], [vs[-1]])
        self.ax.draw_artist(self._line)
        self.ax.draw_artist(self._dot)
        title = f"t = {t:.2f}   u = {u:+.4f}"
        if self.human:
            self._title.set_text(title)
            self.ax.draw_artist(self._title)
            return None
        frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        # the title from cached glyph bitmaps (matplotlib's text layout costs more than the rest)
        self._glyphs.paint(frame, title, self._title_xy)
        return frame

    def show(self, pause: float):
        """Show the last frame in the pyplot window (``human`` mode)."""
        # lazy: matplotlib loads on the first frame, not with the env
        import matplotlib
        import matplotlib.pyplot as plt  # lazy: plotting only (no matplotlib at import)

        self.fig.canvas.blit(self.fig.bbox)
        if matplotlib.get_backend().lower() != "agg":
            plt.pause(pause)

    def close(self):
        if self.human:
            import matplotlib.pyplot as plt  # lazy: matplotlib loads on the first frame, not with the env

            plt.close(self.fig)


class _Glyphs:
    """Bitmaps of the characters of a title, rendered once by matplotlib; ``paint`` writes a
    string into a frame (black on the frame's colours, anti-aliased coverage as alpha)."""

    CHARS = "0123456789.+-=tu e"

    def __init__(self, dpi: float, fontsize: float):
        # lazy: matplotlib loads on the first frame, not with the env
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure  # lazy: plotting only (no matplotlib at import)

        h = int(math.ceil(fontsize * dpi / 72 * 1.6))
        self.height = h
        self.masks = {}
        for ch in self.CHARS:
            fig = Figure(figsize=(2 * h / dpi, h / dpi), dpi=dpi)
            canvas = FigureCanvasAgg(fig)
            text = fig.text(0, 0.28, ch if ch != " " else "t", fontsize=fontsize, ha="left",
                            va="baseline", color="black")
            canvas.draw()
            renderer = canvas.get_renderer()
            width = int(round(text.get_window_extent(renderer).width)) if ch != " " else \
                int(round(fontsize * dpi / 72 * 0.32))
            img = np.asarray(canvas.buffer_rgba())[:, :, 0].astype(np.float32)
            mask = 1.0 - img / 255.0
            self.masks[ch] = np.ascontiguousarray(mask[:, :max(width, 1)]) if ch != " " else \
                np.zeros((h, max(width, 1)), np.float32)

    def paint(self, frame: np.ndarray, text: str, centre: tuple[int, int]):
        """Write ``text`` centred at ``centre`` = (row, column) of ``frame`` (in place)."""
        mask = np.concatenate([self.masks.get(ch, self.masks[" "]) for ch in text], axis=1)
        h, w = mask.shape
        r0 = max(0, centre[0] - h // 2)
        c0 = max(0, centre[1] - w // 2)
        region = frame[r0:r0 + h, c0:c0 + w]
        m = mask[: region.shape[0], : region.shape[1], None]
        region[...] = (region * (1.0 - m)).astype(np.uint8)
