"""Tests of the top-down renderer (lsdiff_env.envs.render)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from lsdiff_env.envs import render  # noqa: E402
from lsdiff_env.envs.render import (  # noqa: E402
    FRAME_KEYS,
    SLIP_COLOUR_STOPS,
    Renderer,
    TrackDrawing,
    slip_colour,
)

W, H = 300, 240


def corner_drawing() -> TrackDrawing:
    """A 90-degree left corner: 40 m straight, arc of radius 30 m, 40 m straight."""
    a = np.linspace(-0.5 * math.pi, 0.0, 40)
    centre = np.vstack(
        [
            np.stack([np.linspace(0.0, 39.0, 40), np.zeros(40)], axis=1),
            np.stack([40.0 + 30.0 * np.cos(a), 30.0 + 30.0 * np.sin(a)], axis=1),
            np.stack([np.full(40, 70.0), np.linspace(31.0, 70.0, 40)], axis=1),
        ]
    )
    return TrackDrawing(centre, 4.0, ((66.0, 70.0), (74.0, 70.0)))


def make_frame(**over) -> dict:
    frame = {
        "x": 20.0,
        "y": 0.0,
        "psi": 0.0,
        "steer": 0.0,
        "wheel_slip": [0.0, 0.0, 0.0, 0.0],
        "trace": np.empty((0, 2)),
        "hud": {},
        "car_length": 4.4,
        "car_width": 1.8,
    }
    frame.update(over)
    return frame


@pytest.fixture(scope="module")
def renderer():
    r = Renderer(corner_drawing(), W, H)
    yield r
    r.close()


def mask_of(image: np.ndarray, colour) -> np.ndarray:
    return np.all(image == np.asarray(colour, dtype=np.uint8), axis=-1)


def centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    assert rows.size > 0, "colour not found in the image"
    return np.array([cols.mean(), rows.mean()])


def test_draw_shape_dtype_and_fresh_array(renderer):
    img = renderer.draw(make_frame())
    assert img.shape == (H, W, 3)
    assert img.dtype == np.uint8
    img[:] = 0  # the caller owns the array: the next frame is unaffected
    assert renderer.draw(make_frame()).any()


def test_draw_needs_no_display():
    r = Renderer(corner_drawing(), 64, 48)
    r.draw(make_frame())
    assert not pygame.display.get_init()
    r.close()


def test_default_size():
    r = Renderer(corner_drawing())
    assert r.draw(make_frame()).shape == (600, 600, 3)
    r.close()


def test_track_fitted_with_y_up(renderer):
    d = renderer.drawing
    px = renderer.world_to_px(d.centre_xy)
    assert np.all(px >= 0) and np.all(px[:, 0] < W) and np.all(px[:, 1] < H)
    # world y up -> image row down: the exit (y = 70 m) is above the entry (y = 0 m).
    assert px[-1, 1] < px[0, 1]
    img = renderer.draw(make_frame(x=-100.0, y=-100.0))  # car off screen
    c = np.round(renderer.world_to_px(np.array([55.0, 2.0]))).astype(int)
    assert tuple(img[c[1], c[0]]) == render._ROAD  # road grey beside the centreline
    assert tuple(img[2, 2]) == render._GRASS


def test_car_drawn_at_pose_and_moves(renderer):
    body = render._BODY
    for x, y, psi in [(20.0, 0.0, 0.0), (70.0, 50.0, 0.5 * math.pi), (61.2, 8.8, 0.8)]:
        img = renderer.draw(make_frame(x=x, y=y, psi=psi))
        got = centroid(mask_of(img, body))
        want = renderer.world_to_px(np.array([x, y]))
        assert np.linalg.norm(got - want) < 3.0, (x, y, got, want)


def test_car_heading(renderer):
    # Along +x the body is wider than tall in the image; along +y, taller than wide.
    for psi, wide in [(0.0, True), (0.5 * math.pi, False)]:
        m = mask_of(renderer.draw(make_frame(x=55.0, y=0.0, psi=psi)), render._BODY)
        rows, cols = np.nonzero(m)
        assert (np.ptp(cols) > np.ptp(rows)) == wide
    # The windscreen is in the front half: ahead of the centre along psi.
    for psi in (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi):
        img = renderer.draw(make_frame(x=55.0, y=20.0, psi=psi))
        d = centroid(mask_of(img, render._GLASS)) - renderer.world_to_px(np.array([55.0, 20.0]))
        ahead = np.array([math.cos(psi), -math.sin(psi)])  # image rows point down
        assert d @ ahead > 2.0


def near_car(renderer, image: np.ndarray, x: float, y: float, r: int = 30) -> np.ndarray:
    """The image with everything farther than r px from the car blanked (legend etc.)."""
    c = np.round(renderer.world_to_px(np.array([x, y]))).astype(int)
    out = np.zeros_like(image)
    rs, cs = slice(max(c[1] - r, 0), c[1] + r), slice(max(c[0] - r, 0), c[0] + r)
    out[rs, cs] = image[rs, cs]
    return out


def test_wheel_colour_follows_slip(renderer):
    green, red = slip_colour(0.0), slip_colour(0.5)
    calm = near_car(renderer, renderer.draw(make_frame(wheel_slip=[0.0] * 4)), 20.0, 0.0)
    assert mask_of(calm, green).sum() > 20 and mask_of(calm, red).sum() == 0
    slide = near_car(renderer, renderer.draw(make_frame(wheel_slip=[0.5] * 4)), 20.0, 0.0)
    assert mask_of(slide, red).sum() > 20 and mask_of(slide, green).sum() == 0
    assert mask_of(slide, red).sum() == mask_of(calm, green).sum()
    # Only the rear-left wheel slides: its red pixels are behind and left of the centre.
    one = renderer.draw(make_frame(wheel_slip=[0.0, 0.0, 0.5, 0.0]))
    one = near_car(renderer, one, 20.0, 0.0)
    d = centroid(mask_of(one, red)) - renderer.world_to_px(np.array([20.0, 0.0]))
    assert d[0] < -3.0 and d[1] < -1.0  # psi = 0: behind = -column, left = -row
    assert mask_of(one, green).sum() > 2 * mask_of(one, red).sum()
    # In between: a yellow-ish wheel at 0.1.
    mid = near_car(renderer, renderer.draw(make_frame(wheel_slip=[0.1] * 4)), 20.0, 0.0)
    assert mask_of(mid, slip_colour(0.1)).sum() == mask_of(calm, green).sum()


def test_front_wheels_turn_with_steer(renderer):
    # Only the FL wheel coloured red: its pixel set changes with steer, the body's does not.
    red = slip_colour(0.5)

    def wheel(frame):
        return mask_of(near_car(renderer, renderer.draw(frame), 55.0, 0.0), red)

    frame = make_frame(x=55.0, wheel_slip=[0.5, 0.0, 0.0, 0.0])
    a, b = wheel(frame), wheel({**frame, "steer": 0.5})
    assert a.sum() > 0 and b.sum() > 0 and np.any(a != b)
    rl = make_frame(x=55.0, wheel_slip=[0.0, 0.0, 0.5, 0.0])
    assert np.array_equal(wheel(rl), wheel({**rl, "steer": 0.5}))


def test_slip_colour_map():
    (s0, c0), (s1, c1), (s2, c2) = SLIP_COLOUR_STOPS
    assert (s0, s1, s2) == (0.0, 0.1, 0.25)
    assert slip_colour(0.0) == c0 and slip_colour(0.1) == c1 and slip_colour(0.25) == c2
    assert slip_colour(3.0) == c2 and slip_colour(-0.1) == c1  # clamped, sign ignored
    assert slip_colour(float("nan")) == render.SLIP_NAN_COLOUR
    mid = slip_colour(0.05)
    assert all(min(a, b) <= m <= max(a, b) for a, b, m in zip(c0, c1, mid, strict=True))
    reds = [slip_colour(s)[1] for s in np.linspace(0.1, 0.25, 7)]  # green channel falls
    assert reds == sorted(reds, reverse=True)


def test_trace_drawn(renderer):
    trace = np.stack([np.full(30, 70.0), np.linspace(35.0, 65.0, 30)], axis=1)
    none = renderer.draw(make_frame(trace=np.empty((0, 2))))
    assert mask_of(none, render._TRACE).sum() == 0
    img = renderer.draw(make_frame(trace=trace))
    m = mask_of(img, render._TRACE)
    assert m.sum() > 20
    got = centroid(m)
    want = renderer.world_to_px(np.array([70.0, 50.0]))
    assert np.linalg.norm(got - want) < 3.0
    # One point, or non-finite rows, are fine.
    renderer.draw(make_frame(trace=np.array([[1.0, 2.0]])))
    bad = trace.copy()
    bad[5] = np.nan
    assert mask_of(renderer.draw(make_frame(trace=bad)), render._TRACE).sum() > 20


def test_hud_text_drawn(renderer):
    if renderer._get_font() is None:
        pytest.skip("pygame.font unavailable")
    plain = renderer.draw(make_frame(hud={}))
    text = renderer.draw(make_frame(hud={"speed": "12.3 m/s", "gear": "2", "diff": "open"}))
    box = (slice(0, H // 3), slice(0, W // 2))
    assert np.any(plain[box] != text[box])
    assert mask_of(text[box], render._TEXT).sum() > 20


def test_without_font_draws_no_text(monkeypatch):
    def no_font(*args, **kwargs):
        raise RuntimeError("no fonts here")

    monkeypatch.setattr(pygame.font, "Font", no_font)
    r = Renderer(corner_drawing(), W, H)
    img = r.draw(make_frame(hud={"speed": "1 m/s"}))
    assert img.shape == (H, W, 3)
    np.testing.assert_array_equal(img, r.draw(make_frame(hud={})))  # the HUD drew nothing
    r.close()


def test_missing_key_raises_value_error_naming_it(renderer):
    for key in FRAME_KEYS:
        frame = make_frame()
        del frame[key]
        with pytest.raises(ValueError, match=f"'{key}'"):
            renderer.draw(frame)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("x", float("nan")),
        ("psi", "north"),
        ("wheel_slip", [0.1, 0.2, 0.3]),
        ("trace", np.zeros((5, 3))),
        ("hud", ["speed"]),
        ("car_length", 0.0),
    ],
)
def test_bad_value_raises_value_error_naming_key(renderer, key, value):
    with pytest.raises(ValueError, match=f"'{key}'"):
        renderer.draw(make_frame(**{key: value}))


def test_show_and_close_headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    r = Renderer(corner_drawing(), W, H)
    img = r.draw(make_frame())
    r.show(img)
    assert pygame.display.get_init()
    r.show(r.draw(make_frame(x=25.0)), fps=1000.0)
    assert pygame.display.get_surface().get_size() == (W, H)
    with pytest.raises(ValueError, match="shape"):
        r.show(np.zeros((10, 10, 3), np.uint8))
    r.close()
    assert not pygame.display.get_init()
    r.close()  # twice is harmless
    assert r.draw(make_frame()).shape == (H, W, 3)  # still usable after close
    r.close()


def test_repeated_centreline_points_and_wide_view():
    c = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [20.0, 5.0], [20.0, 5.0]])
    r = Renderer(TrackDrawing(c, 2.0, ((20.0, 3.0), (20.0, 7.0))), 400, 100)
    img = r.draw(make_frame(x=10.0, y=0.0))
    mid = np.round(r.world_to_px(np.array([5.0, 1.0]))).astype(int)
    assert tuple(img[mid[1], mid[0]]) == render._ROAD
    r.close()


def test_close_without_show_twice():
    r = Renderer(corner_drawing(), W, H)
    r.close()
    r.close()


def test_track_drawing_validation():
    with pytest.raises(ValueError, match="centre_xy"):
        TrackDrawing(np.zeros((1, 2)), 3.0, ((0.0, 0.0), (1.0, 0.0)))
    with pytest.raises(ValueError, match="distinct"):
        TrackDrawing(np.ones((3, 2)), 3.0, ((0.0, 0.0), (1.0, 0.0)))
    with pytest.raises(ValueError, match="half_width"):
        TrackDrawing(np.zeros((2, 2)) + [[0, 0], [1, 0]], 0.0, ((0.0, 0.0), (1.0, 0.0)))
    with pytest.raises(ValueError, match="exit_line"):
        TrackDrawing(np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0, ((0.0, 0.0),))
    d = corner_drawing()
    with pytest.raises(AttributeError):
        d.half_width = 2.0  # type: ignore[misc]
    assert not d.centre_xy.flags.writeable


def test_module_imports_without_pygame():
    code = (
        "import sys; sys.modules['pygame'] = None\n"
        "from lsdiff_env.envs.render import Renderer, TrackDrawing\n"
        "import numpy as np\n"
        "d = TrackDrawing(np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0, ((1, -1), (1, 1)))\n"
        "try:\n"
        "    Renderer(d)\n"
        "except ImportError as e:\n"
        "    assert 'pip install -e \".[render]\"' in str(e), e\n"
        "    print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
