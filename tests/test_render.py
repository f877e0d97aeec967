"""Tests for uuv_env.render: frames, optional fields, headless human mode, validation."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uuv_env.render import (
    Renderer,
    RenderView,
    _hull,
    plot_trajectories,
    render_rgb,
)

BLUE = np.array([0x1F, 0x77, 0xB4])  # colour of group 0
RED = np.array([0xD6, 0x27, 0x28])  # colour of group 1


def _scene(n: int = 9, seed: int = 0) -> dict:
    """A wedge of 5 (group 0) and a column of 4 (group 1) with obstacles and trails."""
    rng = np.random.default_rng(seed)
    wedge = np.array([[0, 0], [-8, 6], [-8, -6], [-16, 12], [-16, -12]], float)
    column = np.array([[-30, -40], [-38, -40], [-46, -40], [-54, -40]], float)
    slots = np.vstack([wedge, column])[:n]
    pos = slots + rng.normal(0, 1.0, slots.shape)
    trails = pos[None] + np.linspace(-20, 0, 15)[:, None, None] * np.array([1.0, 0.0])
    return {
        "positions": pos, "headings": rng.uniform(-np.pi, np.pi, n), "slots": slots,
        "trails": trails, "obstacles": np.array([[20.0, -15.0, 5.0], [-10.0, -60.0, 3.0]]),
        "known": np.repeat(pos[None], n, axis=0) + rng.normal(0, 2, (n, n, 2)), "known_of": 0,
        "group": np.array(([0] * 5 + [1] * 4)[:n]), "reference": np.array([2.0, 0.0]),
        "time": 12.5, "formation_error": 3.25, "title": "test",
    }


def _count(frame: np.ndarray, rgb: np.ndarray, tol: int = 40) -> int:
    """Number of pixels within ``tol`` (per channel) of colour ``rgb``."""
    return int(np.all(np.abs(frame.astype(int) - rgb) <= tol, axis=-1).sum())


@pytest.mark.parametrize("width,height", [(640, 640), (333, 211), (120, 500), (800, 450)])
def test_rgb_shape_and_dtype(width, height):
    """Catches frames whose size is off by a pixel (figsize rounding) or not (H, W, 3) uint8."""
    frame = render_rgb(RenderView(**_scene()), width=width, height=height)
    assert frame.shape == (height, width, 3)
    assert frame.dtype == np.uint8


def test_frame_shows_vehicles_of_each_group():
    """Catches a blank or background-only frame, and group colours not applied."""
    frame = render_rgb(RenderView(**_scene()))
    background = frame[0, 0]
    assert np.any(frame != background, axis=-1).mean() > 0.02
    assert _count(frame, BLUE) > 50
    assert _count(frame, RED) > 50


def test_frame_depends_on_positions():
    """Catches a renderer that ignores the positions (e.g. draws a cached frame)."""
    scene = _scene()
    r = Renderer(320, 320)
    a = r.rgb(RenderView(**scene))
    scene["positions"] = scene["positions"] + np.array([15.0, -5.0])
    b = r.rgb(RenderView(**scene))
    r.close()
    assert np.any(a != b)


def test_explicit_view_is_used():
    """Catches ``view`` being ignored: in a window far from all content, moving it is invisible."""
    far = {**_scene(), "view": (500.0, 600.0, 500.0, 600.0)}
    a = render_rgb(RenderView(**far), 320, 320)
    far["positions"] = far["positions"] + 10.0
    b = render_rgb(RenderView(**far), 320, 320)
    np.testing.assert_array_equal(a, b)
    far["positions"] = far["positions"] + 535.0  # now inside the window
    assert np.any(render_rgb(RenderView(**far), 320, 320) != a)


def test_same_view_same_frame_after_other_frames():
    """Catches artists or axis limits leaking from an earlier frame into the next one."""
    r = Renderer(300, 300)
    first = r.rgb(RenderView(**_scene()))
    other = _scene(n=4, seed=3)
    other["positions"] = other["positions"] * 5 + 200.0
    r.rgb(RenderView(**other))
    again = r.rgb(RenderView(**_scene()))
    r.close()
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, render_rgb(RenderView(**_scene()), 300, 300))


def test_returned_frames_are_not_shared():
    """Catches returning the canvas buffer (or one reused array), which later frames overwrite."""
    r = Renderer(200, 200)
    a = r.rgb(RenderView(**_scene()))
    b = r.rgb(RenderView(**_scene()))
    r.close()
    assert not np.shares_memory(a, b)
    assert a.flags.writeable


@pytest.mark.parametrize("drop", [
    ("slots", "trails", "obstacles", "known", "known_of", "group", "reference", "view"),
    ("known_of",), ("known",), ("obstacles",), ("trails",),
])
def test_optional_fields_may_be_none(drop):
    """Catches optional fields (obstacles, known, slots, ...) being required when None."""
    scene = _scene()
    for key in drop:
        scene[key] = None
    frame = render_rgb(RenderView(**scene), 160, 160)
    assert frame.shape == (160, 160, 3)


@pytest.mark.parametrize("empty", [[], np.zeros((0, 3)), np.zeros(0)])
def test_empty_obstacles(empty):
    """Catches an empty obstacle list (no obstacles in the scenario) raising."""
    render_rgb(RenderView(**{**_scene(), "obstacles": empty}), 160, 160)


def test_nan_in_trails_and_known_is_skipped():
    """Catches unfilled trail entries / not-yet-received beliefs (NaN) breaking auto-fit."""
    scene = _scene()
    scene["trails"][:5] = np.nan
    scene["known"][0, 3] = np.nan
    frame = render_rgb(RenderView(**scene), 200, 200)
    assert _count(frame, BLUE) > 0


def test_human_headless_returns_none(monkeypatch):
    """Catches human mode raising (or opening pyplot) without a display, as in render_test."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    r = Renderer(160, 160)
    assert r.human(RenderView(**_scene())) is None
    assert r.human(RenderView(**_scene())) is None
    assert r._window is None
    bad = RenderView(**_scene())
    bad.headings = np.zeros(3)
    with pytest.raises(ValueError, match="headings"):  # still validated when headless
        r.human(bad)
    r.close()


def test_human_with_non_interactive_backend_returns_none(monkeypatch):
    """Catches human mode raising when DISPLAY is set but the backend is Agg (CI, ssh -X)."""
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.setitem(matplotlib.rcParams, "backend", "agg")
    r = Renderer(160, 160)
    assert r.human(RenderView(**_scene())) is None
    assert r._window is None
    r.close()


def test_close_is_idempotent_and_rgb_after_close_fails():
    """Catches close() raising on a second call, or a closed renderer silently drawing."""
    r = Renderer(160, 160)
    r.close()
    r.close()
    with pytest.raises(RuntimeError):
        r.rgb(RenderView(**_scene()))


@pytest.mark.parametrize("field,value", [
    ("positions", np.zeros((9, 3))),
    ("positions", np.zeros(9)),
    ("positions", np.zeros((0, 2))),
    ("positions", np.full((9, 2), np.nan)),
    ("headings", np.zeros(8)),
    ("slots", np.zeros((8, 2))),
    ("trails", np.zeros((5, 8, 2))),
    ("trails", np.zeros((9, 2))),
    ("obstacles", np.zeros((2, 2))),
    ("obstacles", np.array([[0.0, 0.0, -1.0]])),
    ("known", np.zeros((9, 2))),
    ("known_of", 9),
    ("group", np.zeros(5, dtype=int)),
    ("reference", np.zeros(3)),
    ("view", (0.0, 1.0, 2.0)),
    ("view", (1.0, 0.0, 0.0, 1.0)),
    ("vehicle_length", 0.0),
])
def test_invalid_shapes_raise_value_error_naming_field(field, value):
    """Catches wrong shapes being drawn silently or failing deep in matplotlib."""
    scene = _scene()
    with pytest.raises(ValueError, match=field):
        RenderView(**{**scene, field: value})
    view = RenderView(**scene)
    setattr(view, field, value)  # fields mutated after construction are re-checked
    with pytest.raises(ValueError, match=field):
        render_rgb(view, 160, 160)


def test_too_small_canvas_raises():
    """Catches a canvas too small for the margins producing a negative-size axes."""
    with pytest.raises(ValueError, match="width"):
        Renderer(10, 300)


def test_rendering_does_not_modify_inputs(monkeypatch):
    """Catches the renderer writing into the env's state arrays (it must only read them)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    scene = _scene()
    before = {k: np.copy(v) for k, v in scene.items() if isinstance(v, np.ndarray)}
    for v in scene.values():
        if isinstance(v, np.ndarray):
            v.flags.writeable = False  # any in-place write now raises
    view = RenderView(**scene)
    r = Renderer(200, 200)
    r.rgb(view)
    r.human(view)
    r.close()
    for k, v in before.items():
        assert getattr(view, k) is scene[k]
        np.testing.assert_array_equal(scene[k], v)


@pytest.mark.parametrize("psi,nose", [(0.0, (1, 0)), (np.pi / 2, (0, 1)), (np.pi, (-1, 0))])
def test_hull_points_along_heading(psi, nose):
    """Catches a mirrored / clockwise heading convention (0 = +x, counter-clockwise)."""
    hull = _hull(3.0, -2.0, psi, 2.0)
    np.testing.assert_allclose(hull[0], np.array([3.0, -2.0]) + 1.2 * np.array(nose), atol=1e-12)


def test_plot_trajectories_draws_on_given_axes():
    """Catches the helper drawing elsewhere (pyplot's current axes) or dropping vehicles."""
    scene = _scene()
    traj = scene["trails"]
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    out = plot_trajectories(ax, traj, group=scene["group"], obstacles=scene["obstacles"],
                            slots_final=scene["slots"])
    assert out is ax
    assert len(ax.lines) >= traj.shape[1]
    assert len(ax.patches) == len(scene["obstacles"])
    fig.canvas.draw()
    with pytest.raises(ValueError, match="positions_over_time"):
        plot_trajectories(ax, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="group"):
        plot_trajectories(ax, traj, group=np.zeros(2, dtype=int))
