"""Rendering of the formation-control scene (top-down, world metres).

The renderer only *reads* a :class:`RenderView` snapshot, never writing to its
arrays.  Frames are drawn with Agg on a private :class:`matplotlib.figure.Figure`
(pyplot's global state is untouched); only :meth:`Renderer.human` imports pyplot,
and only when a display is available.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

__all__ = ["RenderView", "Renderer", "plot_trajectories", "render_rgb"]

_DPI = 100
_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e",
            "#17becf", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22")
_OBSTACLE_COLOUR = "#8a8a8a"
_NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _colour(g: int) -> str:
    return _PALETTE[int(g) % len(_PALETTE)]


def _discs(ax, obstacles: np.ndarray) -> None:
    """Obstacles (K, 3) as filled grey discs."""
    for x, y, r in obstacles:
        ax.add_patch(Circle((x, y), r, fc=_OBSTACLE_COLOUR, ec="#555555", alpha=0.8, zorder=1))


def _key(**kw) -> Line2D:
    """Marker-only legend handle."""
    return Line2D([], [], ls="none", **kw)


@dataclass
class RenderView:
    """Snapshot of everything drawn in one frame (all lengths in world metres).

    ``positions`` (N, 2), ``headings`` (N,) in rad (0 = +x, counter-clockwise).
    Optional: ``slots`` (N, 2) target slot of each vehicle; ``trails`` (T, N, 2)
    recent positions (NaN entries are gaps); ``obstacles`` (K, 3) rows
    ``x, y, radius``; ``known`` (N, N, 2) with ``known[i, j]`` where vehicle i
    believes vehicle j is, drawn for vehicle ``known_of`` only (non-finite
    entries are skipped); ``group`` (N,) int sub-formation (colour);
    ``reference`` (2,) reference point.  ``view`` is ``None`` (auto-fit) or
    ``(xmin, xmax, ymin, ymax)``; the aspect is always kept equal, so one axis
    range may be widened to fill the frame.  Shapes are checked on construction
    and again on rendering (``ValueError`` naming the field).
    """

    positions: Any
    headings: Any
    slots: Any = None
    trails: Any = None
    obstacles: Any = None
    known: Any = None
    known_of: int | None = None
    group: Any = None
    reference: Any = None
    time: float = 0.0
    formation_error: float = float("nan")
    title: str = ""
    vehicle_length: float = 1.6
    view: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        _validate(self)


def _arr(name: str, value: Any, shape: tuple, expected: str, dtype=float) -> np.ndarray:
    """``value`` as an array of ``shape`` (``-1`` = any size), else ``ValueError``.

    May return ``value`` itself (no copy): callers only ever read from it.
    """
    try:
        a = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric with shape {expected}: {exc}") from None
    if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape)):
        raise ValueError(f"{name} must have shape {expected}, got {a.shape}")
    return a


def _validate(v: RenderView) -> dict:
    """Check every field of ``v``; return the arrays as a dict (inputs untouched)."""
    pos = _arr("positions", v.positions, (-1, 2), "(N, 2)")
    n = pos.shape[0]
    if n == 0 or not np.all(np.isfinite(pos)):
        raise ValueError(f"positions must be finite with shape (N, 2), N >= 1, got {pos.shape}")
    out = {"positions": pos, "headings": _arr("headings", v.headings, (n,), f"({n},)")}
    if not np.all(np.isfinite(out["headings"])):
        raise ValueError("headings must be finite")
    for key, shape, text in (("slots", (n, 2), f"({n}, 2)"), ("trails", (-1, n, 2), f"(T, {n}, 2)"),
                             ("known", (n, n, 2), f"({n}, {n}, 2)"), ("reference", (2,), "(2,)")):
        value = getattr(v, key)
        out[key] = None if value is None else _arr(key, value, shape, text)
    empty = v.obstacles is None or np.size(v.obstacles) == 0
    ob = out["obstacles"] = np.zeros((0, 3)) if empty else _arr(
        "obstacles", v.obstacles, (-1, 3), "(K, 3) rows x, y, radius")
    if np.any(ob[:, 2] < 0):
        raise ValueError("obstacles radius (column 2) must be >= 0")
    if v.known_of is not None and not (0 <= int(v.known_of) < n):
        raise ValueError(f"known_of must be in [0, {n}) or None, got {v.known_of}")
    out["group"] = np.zeros(n, dtype=int) if v.group is None else _arr(
        "group", v.group, (n,), f"({n},) int", dtype=int)
    w = out["view"] = None if v.view is None else _arr("view", v.view, (4,), "(4,)")
    if w is not None and not (np.all(np.isfinite(w)) and w[0] < w[1] and w[2] < w[3]):
        raise ValueError(f"view must be finite with xmin < xmax, ymin < ymax, got {v.view}")
    if not float(v.vehicle_length) > 0:
        raise ValueError(f"vehicle_length must be > 0, got {v.vehicle_length}")
    return out


def _auto_view(a: dict) -> tuple[float, float, float, float]:
    """Bounding box of all content (incl. obstacle discs) with a margin."""
    pts = [a[k].reshape(-1, 2) for k in ("positions", "slots", "reference", "trails")
           if a[k] is not None]
    ob = a["obstacles"]
    p = np.concatenate([*pts, ob[:, :2] - ob[:, 2:3], ob[:, :2] + ob[:, 2:3]])
    p = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre, span = (lo + hi) / 2, max(float(np.max(hi - lo)), 10.0)
    half = np.maximum((hi - lo) / 2 + 0.08 * span + 2.0, 5.0)
    return (centre[0] - half[0], centre[0] + half[0], centre[1] - half[1], centre[1] + half[1])


def _fit_aspect(lims, aspect: float) -> tuple[float, float, float, float]:
    """Widen ``(xmin, xmax, ymin, ymax)`` about its centre so width/height == ``aspect``."""
    x0, x1, y0, y1 = (float(t) for t in lims)
    cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
    hx, hy = max(hx, hy * aspect), max(hy, hx / aspect)
    return cx - hx, cx + hx, cy - hy, cy + hy


def _hull(x: float, y: float, psi: float, length: float) -> np.ndarray:
    """Vertices of an oriented arrow-like hull (nose along ``psi``)."""
    local = np.array([[0.6, 0.0], [-0.4, 0.32], [-0.22, 0.0], [-0.4, -0.32]]) * length
    c, s = np.cos(psi), np.sin(psi)
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _draw(ax, v: RenderView, a: dict) -> None:
    """Draw the validated scene ``a`` of view ``v`` onto a cleared Axes."""
    pos, grp = a["positions"], a["group"]
    cols = [_colour(g) for g in grp]
    handles: list = []
    box = ax.get_position(original=True)
    fig_w, fig_h = ax.figure.get_size_inches() * ax.figure.dpi
    ax_w, ax_h = box.width * fig_w, box.height * fig_h  # axes size in pixels
    lims = a["view"] if a["view"] is not None else _auto_view(a)
    # Limits are fitted to the box here (not by adjustable="datalim", whose result
    # depends on the data limits left over from earlier frames).
    x0, x1, y0, y1 = _fit_aspect(lims, ax_w / ax_h)
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", adjustable="box")
    # Hull drawn at true size, or at least max(12 px, 3% of the frame) to stay visible.
    length = max(float(v.vehicle_length), max(12.0, 0.03 * min(ax_w, ax_h)) * (x1 - x0) / ax_w)

    if len(a["obstacles"]):
        _discs(ax, a["obstacles"])
        handles.append(Circle((0, 0), 1, fc=_OBSTACLE_COLOUR, ec="#555555", label="obstacle"))
    if a["trails"] is not None:
        for i in range(pos.shape[0]):
            ax.plot(a["trails"][:, i, 0], a["trails"][:, i, 1], color=cols[i], lw=1.0,
                    alpha=0.55, zorder=2)
        handles.append(Line2D([], [], color="#555555", lw=1.0, alpha=0.7, label="trail"))
    if a["slots"] is not None:
        sl = a["slots"]
        ax.add_collection(LineCollection(np.stack([pos, sl], axis=1), colors=cols, lw=0.6,
                                         linestyles=":", alpha=0.8, zorder=3))
        ax.scatter(sl[:, 0], sl[:, 1], s=60, facecolors="none", edgecolors=cols,
                   linewidths=1.3, zorder=3)
        handles.append(_key(marker="o", mfc="none", mec="#555555", ms=7, label="slot"))
    if a["known"] is not None and v.known_of is not None:
        i = int(v.known_of)
        k = a["known"][i]
        ok = np.all(np.isfinite(k), axis=1)
        ok[i] = False
        ax.add_collection(LineCollection(np.stack([k[ok], pos[ok]], axis=1), colors=cols[i],
                                         lw=0.6, alpha=0.35, zorder=3))
        ax.scatter(k[ok, 0], k[ok, 1], s=30, marker="x", color=cols[i], alpha=0.5, zorder=3)
        handles.append(_key(marker="x", color=cols[i], alpha=0.6, label=f"believed by {i}"))
    hulls = [_hull(x, y, psi, length) for (x, y), psi in zip(pos, a["headings"])]
    ax.add_collection(PolyCollection(hulls, facecolors=cols, edgecolors="k", lw=0.6, zorder=5))
    groups = sorted({int(g) for g in grp})
    handles = [_key(marker=(3, 0, -90), color=_colour(g), mec="black", ms=8,
                    label="vehicle" if len(groups) == 1 else f"vehicle (group {g})")
               for g in groups] + handles
    if a["reference"] is not None:
        ax.scatter([a["reference"][0]], [a["reference"][1]], marker="*", s=120,
                   color="gold", edgecolors="black", linewidths=0.6, zorder=6)
        handles.append(_key(marker="*", color="gold", mec="black", ms=10, label="reference"))

    ax.legend(handles=handles, loc="best", fontsize=7, framealpha=0.85)
    ax.text(0.02, 0.98, f"t = {float(v.time):.1f} s\nformation error = "
            f"{float(v.formation_error):.2f} m", transform=ax.transAxes, va="top",
            ha="left", fontsize=8, family="monospace",
            bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85,
                  "edgecolor": "#999999"})
    ax.set_title(str(v.title), fontsize=10)


class Renderer:
    """Reusable renderer: one cached Agg figure of ``width`` x ``height`` pixels.

    ``rgb(view)`` returns an (H, W, 3) uint8 frame.  ``human(view)`` shows the
    same frame in a pyplot window if a display and an interactive backend are
    available; otherwise (headless) it does nothing.  It always returns None.
    """

    def __init__(self, width: int = 640, height: int = 640) -> None:
        if int(width) < 96 or int(height) < 96:
            raise ValueError(f"width and height must be >= 96 px, got {width}x{height}")
        self.width, self.height = int(width), int(height)
        self._fig = Figure(figsize=(self.width / _DPI, self.height / _DPI), dpi=_DPI)
        self._canvas = FigureCanvasAgg(self._fig)
        # Margins in pixels (tick labels, axis labels, title) so any size fits.
        left, bottom = 52 / self.width, 38 / self.height
        box = (left, bottom, 1 - left - 12 / self.width, 1 - bottom - 26 / self.height)
        self._ax = ax = self._fig.add_axes(box)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.4, alpha=0.4)
        self._window: Any = None  # (pyplot figure, AxesImage) once shown
        self._human_ok: bool | None = None

    def rgb(self, view: RenderView) -> np.ndarray:
        """Draw ``view`` and return a fresh (H, W, 3) uint8 array."""
        if self._fig is None:
            raise RuntimeError("Renderer is closed")
        arrays = _validate(view)
        ax = self._ax
        # Remove last frame's artists instead of ax.clear(): keeping the axes'
        # ticks and labels alive roughly halves the time per frame.
        for art in [*ax.patches, *ax.lines, *ax.collections, *ax.texts, ax.get_legend()]:
            if art is not None:
                art.remove()
        _draw(ax, view, arrays)
        self._canvas.draw()
        return np.array(np.asarray(self._canvas.buffer_rgba())[..., :3])  # a copy

    def _can_show(self) -> bool:
        """True if a display exists and pyplot's backend is interactive."""
        if not (sys.platform.startswith(("win", "darwin"))
                or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            return False
        try:
            import matplotlib.pyplot as plt

            backend = str(plt.get_backend()).lower()
        except Exception:
            return False
        return backend not in _NON_INTERACTIVE and "inline" not in backend

    def human(self, view: RenderView) -> None:
        """Show ``view`` in a window; when headless only validates ``view`` (no drawing)."""
        if self._human_ok is None:
            self._human_ok = self._can_show()
        if not self._human_ok:
            _validate(view)
            return
        try:
            import matplotlib.pyplot as plt

            frame = self.rgb(view)
            if self._window is None or not plt.fignum_exists(self._window[0].number):
                fig = plt.figure(figsize=(self.width / _DPI, self.height / _DPI), dpi=_DPI)
                ax = fig.add_axes((0, 0, 1, 1))
                ax.set_axis_off()
                self._window = (fig, ax.imshow(frame))
                plt.show(block=False)
            else:
                self._window[1].set_data(frame)
            self._window[0].canvas.draw_idle()
            plt.pause(0.001)
        except Exception as exc:
            warnings.warn(f"human rendering disabled: {exc}", RuntimeWarning, stacklevel=2)
            self._human_ok = False

    def close(self) -> None:
        """Close the window (if any) and release the figure; safe to call twice."""
        if self._window is not None:
            with contextlib.suppress(Exception):
                import matplotlib.pyplot as plt

                plt.close(self._window[0])
            self._window = None
        if self._fig is not None:
            self._fig.clear()
            self._fig = None


def render_rgb(view: RenderView, width: int = 640, height: int = 640) -> np.ndarray:
    """One-off (H, W, 3) uint8 frame of ``view``; use :class:`Renderer` in loops."""
    r = Renderer(width, height)  # a plain Figure: garbage-collected even if rgb() raises
    frame = r.rgb(view)
    r.close()
    return frame


def plot_trajectories(ax, positions_over_time, group=None, obstacles=None, slots_final=None):
    """Draw paper-style trajectories (T, N, 2) on a given matplotlib ``ax``.

    Each vehicle's path is a line coloured by ``group`` (N,), with a circle at
    the start and a triangle at the end; ``obstacles`` (K, 3) are grey discs and
    ``slots_final`` (N, 2) hollow squares.  Sets an equal aspect; returns ``ax``.
    """
    p = _arr("positions_over_time", positions_over_time, (-1, -1, 2), "(T, N, 2)")
    if 0 in p.shape:
        raise ValueError(f"positions_over_time must have shape (T, N, 2), T, N >= 1; {p.shape}")
    n = p.shape[1]
    grp = np.zeros(n, dtype=int) if group is None else _arr("group", group, (n,), f"({n},)", int)
    if obstacles is not None and np.size(obstacles):
        _discs(ax, _arr("obstacles", obstacles, (-1, 3), "(K, 3)"))
    d = p[-1] - p[max(p.shape[0] - 2, 0)]
    end_deg = np.degrees(np.arctan2(d[:, 1], d[:, 0])) - 90.0  # triangle tip along motion
    for i in range(n):
        c = _colour(grp[i])
        ax.plot(p[:, i, 0], p[:, i, 1], color=c, lw=1.2, zorder=2)
        ax.plot(p[0, i, 0], p[0, i, 1], "o", color=c, ms=4, zorder=3)
        ax.plot(p[-1, i, 0], p[-1, i, 1], marker=(3, 0, end_deg[i]), color=c, mec="black",
                ms=7, ls="none", zorder=4)
    if slots_final is not None:
        s = _arr("slots_final", slots_final, (n, 2), f"({n}, 2)")
        ax.scatter(s[:, 0], s[:, 1], marker="s", s=40, facecolors="none",
                   edgecolors=[_colour(g) for g in grp], zorder=3)
    handles = [Line2D([], [], color="#555555", lw=1.2, label="trajectory"),
               _key(marker="o", color="#555555", ms=4, label="start"),
               _key(marker=(3, 0, -90), color="#555555", ms=7, label="end")]
    if slots_final is not None:
        handles.append(_key(marker="s", mfc="none", mec="#555555", label="final slot"))
    ax.legend(handles=handles, fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.grid(True, lw=0.4, alpha=0.4)
    return ax
