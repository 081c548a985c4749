"""Top-down renderer for the limited-slip-differential cornering environment.

The renderer draws the road (grey surface, white edge lines, dashed centreline and a
chequered exit line), the trace of past car positions, the car as an oriented rectangle
with four wheels coloured by their combined slip, and a head-up display of text lines.

The whole track is fitted in the window once, from its bounding box plus a margin
(uniform scale, y up), and the static part of the picture is rasterised once into a
background image; :meth:`Renderer.draw` then only copies that background and draws the
car, the trace and the text. :meth:`Renderer.draw` never touches the display, so
``render_mode="rgb_array"`` works headless; only :meth:`Renderer.show` opens a window.

pygame is imported lazily, when a :class:`Renderer` is built, so this module imports
without it. Install it from a checkout with ``pip install -e ".[render]"``.

Wheel-slip colour map (see :data:`SLIP_COLOUR_STOPS` and :func:`slip_colour`): the
combined slip magnitude ``|s|`` (dimensionless) is mapped piecewise linearly through
green (0) -> yellow (0.1) -> red (0.25) and held at red above 0.25; a non-finite slip
is drawn grey.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "FRAME_KEYS",
    "SLIP_COLOUR_STOPS",
    "Renderer",
    "TrackDrawing",
    "slip_colour",
]

_PYGAME_MISSING = ('rendering needs pygame: pip install -e ".[render]" in the lsdiff-env '
                   'checkout (or pip install pygame)')

FRAME_KEYS: tuple[str, ...] = (
    "x",
    "y",
    "psi",
    "steer",
    "wheel_slip",
    "trace",
    "hud",
    "car_length",
    "car_width",
)
"""Keys every frame passed to :meth:`Renderer.draw` must have."""

Colour = tuple[int, int, int]

SLIP_COLOUR_STOPS: tuple[tuple[float, Colour], ...] = (
    (0.0, (40, 200, 70)),  # green: rolling, little slip
    (0.1, (250, 215, 30)),  # yellow: around the tyre's force peak
    (0.25, (230, 35, 35)),  # red: sliding (held for |s| >= 0.25)
)
"""Colour map of the wheels: ``(combined slip magnitude [-], RGB)`` stops, interpolated
linearly in RGB between stops and clamped outside them."""

SLIP_NAN_COLOUR: Colour = (150, 150, 150)
"""Colour of a wheel whose slip is not finite."""

# Palette of the static picture and the car (RGB).
_GRASS = (58, 92, 60)
_ROAD = (92, 92, 96)
_EDGE = (235, 235, 235)
_CENTRE = (200, 200, 200)
_TRACE = (80, 215, 255)
_BODY = (40, 95, 210)
_BODY_EDGE = (15, 30, 70)
_GLASS = (150, 200, 240)
_WHEEL_EDGE = (15, 15, 15)
_TEXT = (245, 245, 245)
_HUD_BOX = (0, 0, 0, 150)

# Font users, so that ``pygame.font.quit()`` runs only when the last renderer closes and
# only if the renderers initialised the font module themselves.
_font_state: dict[str, Any] = {"users": 0, "owned": False}


def slip_colour(slip: float) -> Colour:
    """Colour of a wheel for its combined slip.

    Parameters
    ----------
    slip : float
        Combined slip magnitude of the wheel [-]; the sign is ignored.

    Returns
    -------
    tuple of int
        RGB colour (0..255): green at 0, yellow at 0.1, red at 0.25 and above, linear in
        between (:data:`SLIP_COLOUR_STOPS`); :data:`SLIP_NAN_COLOUR` if ``slip`` is not
        finite.
    """
    s = abs(float(slip))
    if not math.isfinite(s):
        return SLIP_NAN_COLOUR
    xs = [p for p, _ in SLIP_COLOUR_STOPS]
    r, g, b = (
        int(round(float(np.interp(s, xs, [c[i] for _, c in SLIP_COLOUR_STOPS]))))
        for i in range(3)
    )
    return (r, g, b)


@dataclass(frozen=True, eq=False)
class TrackDrawing:
    """What the renderer needs to know about the road.

    Parameters
    ----------
    centre_xy : numpy.ndarray
        Centreline polyline, shape ``(n, 2)``, ``n >= 2``, world x and y [m]. Stored as a
        read-only float copy.
    half_width : float
        Half the road width [m], > 0.
    exit_line : tuple of two (float, float)
        End points of the exit (finish) line segment, world x and y [m].

    Raises
    ------
    ValueError
        If the centreline is not a finite ``(n, 2)`` array of ``n >= 2`` points, not all
        equal, the half width is not a positive finite number, or the exit line is not
        two finite points.
    """

    centre_xy: np.ndarray
    half_width: float
    exit_line: tuple[tuple[float, float], tuple[float, float]]

    def __post_init__(self) -> None:
        c = np.array(self.centre_xy, dtype=float)
        if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 2:
            raise ValueError(f"centre_xy must have shape (n >= 2, 2), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError("centre_xy must be finite")
        if not np.any(c[1:] != c[:-1]):
            raise ValueError("centre_xy must contain at least two distinct points")
        c.setflags(write=False)
        hw = float(self.half_width)
        if not (math.isfinite(hw) and hw > 0.0):
            raise ValueError(f"half_width must be a positive finite number, got {hw}")
        e = np.array(self.exit_line, dtype=float)
        if e.shape != (2, 2) or not np.all(np.isfinite(e)):
            raise ValueError("exit_line must be two finite (x, y) points")
        exit_line = ((float(e[0, 0]), float(e[0, 1])), (float(e[1, 0]), float(e[1, 1])))
        object.__setattr__(self, "centre_xy", c)
        object.__setattr__(self, "half_width", hw)
        object.__setattr__(self, "exit_line", exit_line)


@dataclass(frozen=True, eq=False)
class _Frame:
    """A validated frame (see :meth:`Renderer.draw`)."""

    x: float
    y: float
    psi: float
    steer: float
    wheel_slip: tuple[float, float, float, float]
    trace: np.ndarray
    hud: tuple[str, ...]
    car_length: float
    car_width: float
    wheelbase: float


def _import_pygame() -> ModuleType:
    """Import pygame, hiding its greeting, or raise an ImportError saying how to get it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(_PYGAME_MISSING) from exc
    return pygame


def _number(frame: Mapping[str, Any], key: str, *, positive: bool = False) -> float:
    """``frame[key]`` as a finite float (positive if asked), else a ValueError naming it."""
    try:
        v = float(frame[key])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"frame[{key!r}] must be a number, got {frame[key]!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"frame[{key!r}] must be finite, got {v}")
    if positive and v <= 0.0:
        raise ValueError(f"frame[{key!r}] must be > 0, got {v}")
    return v


def _parse_frame(frame: Mapping[str, Any]) -> _Frame:
    """Check a frame and convert it to a :class:`_Frame`.

    Raises
    ------
    ValueError
        Naming the first offending key: missing, wrong type or shape, or not finite.
    """
    if not isinstance(frame, Mapping):
        raise ValueError(f"frame must be a mapping with keys {FRAME_KEYS}, got {type(frame)}")
    missing = [k for k in FRAME_KEYS if k not in frame]
    if missing:
        names = ", ".join(repr(k) for k in missing)
        raise ValueError(f"frame is missing key(s) {names}; a frame needs {FRAME_KEYS}")
    x = _number(frame, "x")
    y = _number(frame, "y")
    psi = _number(frame, "psi")
    steer = _number(frame, "steer")
    length = _number(frame, "car_length", positive=True)
    width = _number(frame, "car_width", positive=True)
    wheelbase = _number(frame, "wheelbase", positive=True) if "wheelbase" in frame else (
        0.6 * length
    )
    try:
        slip = np.asarray(frame["wheel_slip"], dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError("frame['wheel_slip'] must be 4 numbers (FL, FR, RL, RR)") from exc
    if slip.size != 4:
        raise ValueError(
            f"frame['wheel_slip'] must be 4 numbers (FL, FR, RL, RR), got {slip.size}"
        )
    try:
        trace = np.asarray(frame["trace"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError("frame['trace'] must be a (k, 2) array of positions [m]") from exc
    if trace.size == 0:
        trace = np.empty((0, 2))
    if trace.ndim != 2 or trace.shape[1] != 2:
        raise ValueError(f"frame['trace'] must have shape (k, 2), got {trace.shape}")
    trace = trace[np.all(np.isfinite(trace), axis=1)]
    hud = frame["hud"]
    if not isinstance(hud, Mapping):
        raise ValueError(f"frame['hud'] must be a mapping str -> str, got {type(hud)}")
    lines = tuple(f"{k}: {v}" if str(k) else str(v) for k, v in hud.items())
    return _Frame(
        x=x,
        y=y,
        psi=psi,
        steer=steer,
        wheel_slip=(float(slip[0]), float(slip[1]), float(slip[2]), float(slip[3])),
        trace=trace,
        hud=lines,
        car_length=length,
        car_width=width,
        wheelbase=wheelbase,
    )


def _unit_normals(p: np.ndarray) -> np.ndarray:
    """Left unit normals of the segments of a polyline ``p`` (n, 2): shape (n - 1, 2)."""
    d = np.diff(p, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    norm = np.hypot(n[:, 0], n[:, 1])
    norm[norm == 0.0] = 1.0
    return n / norm[:, None]


def _offset_polyline(p: np.ndarray, dist: float) -> np.ndarray:
    """Polyline ``p`` (n, 2) offset by ``dist`` to its left (mitred joints).

    Repeated consecutive points are dropped first, so the result may have fewer rows.
    """
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.any(p[1:] != p[:-1], axis=1)
    p = p[keep]
    if len(p) < 2:
        return p
    seg = _unit_normals(p)
    vert = np.empty_like(p)
    vert[0], vert[-1] = seg[0], seg[-1]
    if len(p) > 2:
        m = seg[:-1] + seg[1:]
        mn = np.hypot(m[:, 0], m[:, 1])
        m = m / np.where(mn == 0.0, 1.0, mn)[:, None]
        cos_half = np.sum(m * seg[1:], axis=1)
        vert[1:-1] = m / np.clip(cos_half, 0.25, None)[:, None]  # mitre, capped at 4x
    return p + dist * vert


def _segment_quad(p0: np.ndarray, p1: np.ndarray, width: float) -> list[tuple[float, float]]:
    """Corners of a rectangle of ``width`` centred on the segment ``p0``-``p1`` (pixels)."""
    d = p1 - p0
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(d[0], d[1])), 1e-12) * (0.5 * width)
    return [(float(q[0]), float(q[1])) for q in (p0 + n, p1 + n, p1 - n, p0 - n)]


class Renderer:
    """Top-down renderer of the cornering scene (pygame, headless for rgb_array).

    Parameters
    ----------
    drawing : TrackDrawing
        The road to draw.
    width, height : int, optional
        Image size [px]; default 600 x 600.
    margin_px : int, optional
        Margin kept between the road's bounding box and the image border [px].
    min_car_px : float, optional
        Smallest drawn car length [px]. If the car at the track's scale would be shorter
        than this, it is drawn enlarged about its pose, so the wheels' colours stay
        readable; its position is never changed. 0 draws it strictly to scale.

    Raises
    ------
    ImportError
        If pygame is not installed.
    TypeError
        If ``drawing`` is not a :class:`TrackDrawing`.
    ValueError
        If the image is smaller than 16 x 16 px or the margin leaves no room.

    Notes
    -----
    The car rectangle is centred on the pose ``(x, y)`` and points along ``psi``.
    The axles are at +-``wheelbase``/2 from the centre (optional frame key, default
    0.6 ``car_length``); the wheel centres are on the body sides, at +-``car_width``/2,
    so that the wheels stand half out of the body and their colours stay visible. Wheels
    are drawn at least 6 x 4 px.
    pygame has one window per process, so only one renderer at a time should
    :meth:`show`.
    """

    def __init__(
        self,
        drawing: TrackDrawing,
        width: int = 600,
        height: int = 600,
        *,
        margin_px: int = 20,
        min_car_px: float = 36.0,
    ) -> None:
        self._pg = _import_pygame()
        if not isinstance(drawing, TrackDrawing):
            raise TypeError(f"drawing must be a TrackDrawing, got {type(drawing)}")
        width, height = int(width), int(height)
        if width < 16 or height < 16:
            raise ValueError(f"image must be at least 16 x 16 px, got {width} x {height}")
        if not (0 <= int(margin_px) and 2 * int(margin_px) <= min(width, height) - 8):
            raise ValueError(f"margin_px out of range: {margin_px}")
        self.drawing = drawing
        self.width = width
        self.height = height
        self.min_car_px = float(min_car_px)
        self._font: Any = None
        self._font_tried = False
        self._text_cache: dict[str, Any] = {}
        self._window: Any = None
        self._clock: Any = None
        self._display_owned = False
        self._fit(int(margin_px))
        # Drawing happens on a 32-bit surface (pygame 2.6's anti-aliased lines crash on
        # 24-bit ones); each frame is then blitted onto a 24-bit surface that wraps a numpy
        # buffer, and draw() returns a copy of that buffer (~0.2 ms for 600 x 600).
        pg = self._pg
        self._surface = pg.Surface((width, height), 0, 32)
        self._rgb = np.zeros((height, width, 3), dtype=np.uint8)
        self._rgb_surface = pg.image.frombuffer(self._rgb, (width, height), "RGB")
        self._background = pg.Surface((width, height), 0, 32)
        self._render_background(self._background)

    # ------------------------------------------------------------------ geometry
    def _fit(self, margin_px: int) -> None:
        """World -> pixel transform fitting the road's bounding box in the image."""
        d = self.drawing
        pts = np.vstack([d.centre_xy, np.asarray(d.exit_line)])
        lo = pts.min(axis=0) - d.half_width
        hi = pts.max(axis=0) + d.half_width
        span = hi - lo
        self._scale = min(
            (self.width - 2 * margin_px) / span[0], (self.height - 2 * margin_px) / span[1]
        )
        self._world_centre = 0.5 * (lo + hi)
        self._px_centre = np.array([0.5 * self.width, 0.5 * self.height])

    @property
    def scale(self) -> float:
        """Pixels per metre of the world -> pixel transform [px/m]."""
        return float(self._scale)

    def world_to_px(self, xy: np.ndarray) -> np.ndarray:
        """Map world points to pixel coordinates.

        Parameters
        ----------
        xy : array_like
            World points [m], shape ``(..., 2)``.

        Returns
        -------
        numpy.ndarray
            Pixel coordinates (column, row) [px], same shape, float; row 0 is the top of
            the image (world y points up).
        """
        p = np.asarray(xy, dtype=float)
        out = np.empty_like(p)
        out[..., 0] = self._px_centre[0] + (p[..., 0] - self._world_centre[0]) * self._scale
        out[..., 1] = self._px_centre[1] - (p[..., 1] - self._world_centre[1]) * self._scale
        return out

    # ------------------------------------------------------------------ text
    def _get_font(self) -> Any:
        """The HUD font, or None when pygame.font is unavailable (then no text is drawn)."""
        if self._font is None and not self._font_tried:
            self._font_tried = True
            pg = self._pg
            try:
                first = _font_state["users"] == 0
                if first:
                    _font_state["owned"] = not pg.font.get_init()
                    pg.font.init()
                try:
                    self._font = pg.font.Font(None, max(12, self.height // 38))
                except Exception:
                    if first and _font_state["owned"]:
                        pg.font.quit()
                    raise
                _font_state["users"] += 1
            except Exception:  # no SDL_ttf, no default font, ...: draw without text
                self._font = None
        return self._font

    def _release_font(self) -> None:
        """Drop this renderer's font; quit pygame.font after the last user, if ours."""
        self._text_cache.clear()
        self._font_tried = False
        if self._font is None:
            return
        self._font = None
        _font_state["users"] -= 1
        if _font_state["users"] <= 0:
            _font_state["users"] = 0
            if _font_state["owned"]:
                try:
                    self._pg.font.quit()
                except Exception:
                    pass
            _font_state["owned"] = False

    def _text(self, text: str, colour: Colour = _TEXT) -> Any:
        """Rendered text surface (cached), or None without a font."""
        font = self._get_font()
        if font is None:
            return None
        key = f"{colour}|{text}"
        surf = self._text_cache.get(key)
        if surf is None:
            if len(self._text_cache) > 512:
                self._text_cache.clear()
            try:
                surf = font.render(text, True, colour)
            except Exception:
                return None
            self._text_cache[key] = surf
        return surf

    # ------------------------------------------------------------------ background
    def _render_background(self, surf: Any) -> None:
        """Rasterise the static picture (grass, road, lines, scale bar, legend) on ``surf``."""
        pg = self._pg
        surf.fill(_GRASS)
        d = self.drawing
        c = self.world_to_px(d.centre_xy)
        # Road surface: one polygon, left edge out and right edge back (mitred offsets of
        # the centreline); square ends at the first and last centreline points.
        left = self.world_to_px(_offset_polyline(d.centre_xy, d.half_width))
        right = self.world_to_px(_offset_polyline(d.centre_xy, -d.half_width))
        pg.draw.polygon(surf, _ROAD, np.vstack([left, right[::-1]]).tolist())
        # Dashed centreline: 10 px dashes, 10 px gaps along the arc length.
        seg = np.hypot(*np.diff(c, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        if s[-1] > 20.0:
            t = np.arange(0.0, s[-1], 5.0)
            pts = np.stack([np.interp(t, s, c[:, 0]), np.interp(t, s, c[:, 1])], axis=1)
            for i in range(0, len(pts) - 1, 4):
                pg.draw.aaline(surf, _CENTRE, tuple(pts[i]), tuple(pts[i + 1]))
        # Edge lines (2 px), from the world offsets so that they match the road width.
        edge_w = max(2, int(round(0.15 * self._scale)))
        for e in (left, right):
            pg.draw.lines(surf, _EDGE, False, e.tolist(), edge_w)
        # Exit line: chequered black / white, about 1 m thick (at least 4 px).
        a, b = self.world_to_px(np.asarray(d.exit_line))
        length = float(np.hypot(*(b - a)))
        thick = max(4.0, 1.0 * self._scale)
        n = max(2, int(length // thick))
        for k in range(n):
            p0 = a + (b - a) * (k / n)
            p1 = a + (b - a) * ((k + 1) / n)
            for row, off in enumerate((-0.25 * thick, 0.25 * thick)):
                nrm = np.array([-(b - a)[1], (b - a)[0]]) / max(length, 1e-12) * off
                colour = (245, 245, 245) if (k + row) % 2 == 0 else (20, 20, 20)
                pg.draw.polygon(surf, colour, _segment_quad(p0 + nrm, p1 + nrm, 0.5 * thick))
        self._draw_scale_bar(surf)
        self._draw_legend(surf)

    def _draw_scale_bar(self, surf: Any) -> None:
        """A bar of a round length [m] with its label, bottom left."""
        target_m = 0.2 * self.width / self._scale
        mag = 10.0 ** math.floor(math.log10(target_m))
        metres = max(m * mag for m in (1.0, 2.0, 5.0) if m * mag <= target_m)
        px = metres * self._scale
        x0, y0 = 10.0, self.height - 12.0
        self._pg.draw.line(surf, _EDGE, (x0, y0), (x0 + px, y0), 2)
        for x in (x0, x0 + px):
            self._pg.draw.line(surf, _EDGE, (x, y0 - 4), (x, y0 + 3), 2)
        label = self._text(f"{metres:g} m")
        if label is not None:
            surf.blit(label, (x0 + 0.5 * px - 0.5 * label.get_width(), y0 - 4 - label.get_height()))

    def _draw_legend(self, surf: Any) -> None:
        """Colour bar of the wheel-slip map (0 .. 0.3), bottom right."""
        bar_w, bar_h = 120, 8
        x0, y0 = self.width - bar_w - 12, self.height - 14
        top = SLIP_COLOUR_STOPS[-1][0] * 1.2
        for i in range(bar_w):
            self._pg.draw.line(
                surf, slip_colour(top * (i + 0.5) / bar_w), (x0 + i, y0), (x0 + i, y0 + bar_h)
            )
        self._pg.draw.rect(surf, _WHEEL_EDGE, (x0 - 1, y0 - 1, bar_w + 2, bar_h + 2), 1)
        title = self._text("wheel slip")
        if title is not None:
            surf.blit(title, (x0, y0 - 2 - 2 * title.get_height()))
        for v in (0.0, 0.1, 0.25):
            lab = self._text(f"{v:g}")
            if lab is None:
                break
            xv = x0 + v / top * bar_w
            self._pg.draw.line(surf, _EDGE, (xv, y0 - 3), (xv, y0 - 1))
            left = min(max(xv - 0.5 * lab.get_width(), x0 - 4), x0 + bar_w - lab.get_width() + 4)
            surf.blit(lab, (left, y0 - 3 - lab.get_height()))

    # ------------------------------------------------------------------ frame
    def draw(self, frame: Mapping[str, Any]) -> np.ndarray:
        """Draw one frame.

        Parameters
        ----------
        frame : mapping
            ``x``, ``y`` (car position [m]), ``psi`` (heading [rad], body x axis forward),
            ``steer`` (road-wheel angle [rad], + left), ``wheel_slip`` (4 combined slip
            magnitudes [-] of FL, FR, RL, RR), ``trace`` ((k, 2) past positions [m];
            non-finite rows are skipped), ``hud`` (mapping str -> str, drawn in order as
            ``"key: value"`` lines, top left; an empty key draws the value alone),
            ``car_length``, ``car_width`` [m].
            Optional: ``wheelbase`` [m] (default 0.6 ``car_length``).

        Returns
        -------
        numpy.ndarray
            RGB image, shape ``(height, width, 3)``, dtype uint8 (a new array).

        Raises
        ------
        ValueError
            If a key is missing or its value is malformed or not finite; the message names
            the key.
        """
        f = _parse_frame(frame)
        surf = self._surface
        surf.blit(self._background, (0, 0))
        self._draw_trace(surf, f.trace)
        self._draw_car(surf, f)
        self._draw_hud(surf, f.hud)
        self._rgb_surface.blit(surf, (0, 0))
        return self._rgb.copy()

    def _draw_trace(self, surf: Any, trace: np.ndarray) -> None:
        """Polyline of past positions, 2 px, thinned to one point per pixel moved."""
        if len(trace) < 2:
            return
        p = np.round(self.world_to_px(trace))
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.any(p[1:] != p[:-1], axis=1)
        p = p[keep]
        if len(p) >= 2:
            self._pg.draw.lines(surf, _TRACE, False, p.tolist(), 2)

    def _draw_car(self, surf: Any, f: _Frame) -> None:
        """Body, windscreen and four slip-coloured wheels (fronts turned by steer)."""
        pg = self._pg
        k = self._scale * max(1.0, self.min_car_px / (f.car_length * self._scale))  # px/m
        centre = self.world_to_px(np.array([f.x, f.y]))
        cp, sp = math.cos(f.psi), math.sin(f.psi)

        def place(local: np.ndarray, angle: float = 0.0, at: tuple[float, float] = (0, 0)):
            """Body-frame points [px] (rotated by ``angle`` about ``at``) -> image points."""
            ca, sa = math.cos(angle), math.sin(angle)
            lx = at[0] + ca * local[:, 0] - sa * local[:, 1]
            ly = at[1] + sa * local[:, 0] + ca * local[:, 1]
            px = centre[0] + cp * lx - sp * ly
            py = centre[1] - (sp * lx + cp * ly)  # image rows grow downwards
            return np.stack([px, py], axis=1).tolist()

        def rect(half_l: float, half_w: float, x0: float = 0.0) -> np.ndarray:
            return np.array(
                [[x0 + half_l, half_w], [x0 - half_l, half_w], [x0 - half_l, -half_w],
                 [x0 + half_l, -half_w]]
            )

        hl, hw = 0.5 * f.car_length * k, 0.5 * f.car_width * k
        body = place(rect(hl, hw))
        pg.draw.polygon(surf, _BODY, body)
        pg.draw.polygon(surf, _BODY_EDGE, body, 1)
        glass = np.array(
            [[0.50 * hl, 0.74 * hw], [0.22 * hl, 0.84 * hw], [0.22 * hl, -0.84 * hw],
             [0.50 * hl, -0.74 * hw]]
        )
        pg.draw.polygon(surf, _GLASS, place(glass))
        wl = max(0.17 * f.car_length * k, 6.0)  # wheel length [px]
        ww = max(0.13 * f.car_width * k, 4.0)  # wheel width [px]
        ax = 0.5 * f.wheelbase * k
        ty = hw  # wheel centres on the body sides, so that half of each wheel shows
        wheels = (  # FL, FR, RL, RR: (centre in body frame [px], angle [rad])
            ((ax, ty), f.steer),
            ((ax, -ty), f.steer),
            ((-ax, ty), 0.0),
            ((-ax, -ty), 0.0),
        )
        shape = rect(0.5 * wl, 0.5 * ww)
        for (at, angle), slip in zip(wheels, f.wheel_slip, strict=True):
            pts = place(shape, angle, at)
            pg.draw.polygon(surf, slip_colour(slip), pts)
            pg.draw.polygon(surf, _WHEEL_EDGE, pts, 1)

    def _draw_hud(self, surf: Any, lines: tuple[str, ...]) -> None:
        """Text lines on a translucent box, top left (nothing without a font)."""
        if not lines:
            return
        texts = [self._text(t) for t in lines]
        if any(t is None for t in texts):
            return
        pad, gap = 6, 1
        w = max(t.get_width() for t in texts) + 2 * pad
        h = sum(t.get_height() + gap for t in texts) + 2 * pad - gap
        box = self._pg.Surface((w, h), self._pg.SRCALPHA)
        box.fill(_HUD_BOX)
        surf.blit(box, (6, 6))
        y = 6 + pad
        for t in texts:
            surf.blit(t, (6 + pad, y))
            y += t.get_height() + gap

    # ------------------------------------------------------------------ window
    def show(self, image: np.ndarray, fps: float | None = None) -> None:
        """Show an image in the window ("human" mode), opening the window on first use.

        Parameters
        ----------
        image : numpy.ndarray
            RGB image, shape ``(height, width, 3)``, uint8 (as returned by :meth:`draw`).
        fps : float, optional
            If given, wait so that successive calls run at most at this rate [1/s].

        Raises
        ------
        ValueError
            If the image has the wrong shape.
        """
        pg = self._pg
        img = np.ascontiguousarray(image, dtype=np.uint8)
        if img.shape != (self.height, self.width, 3):
            raise ValueError(
                f"image must have shape {(self.height, self.width, 3)}, got {img.shape}"
            )
        if self._window is None:
            if not pg.display.get_init():
                pg.display.init()
                self._display_owned = True
            self._window = pg.display.set_mode((self.width, self.height))
            pg.display.set_caption("lsdiff-env")
            self._clock = pg.time.Clock()
        self._window.blit(pg.image.frombuffer(img, (self.width, self.height), "RGB"), (0, 0))
        pg.event.pump()
        pg.display.flip()
        if fps is not None and fps > 0:
            self._clock.tick(fps)

    def close(self) -> None:
        """Close the window (if open) and release pygame's display and font modules.

        Calling it again is harmless. The renderer may still be used afterwards: draw()
        takes the font again and show() opens a new window.
        """
        if self._window is not None:
            self._window = None
            self._clock = None
            if self._display_owned:
                try:
                    self._pg.display.quit()
                except Exception:
                    pass
                self._display_owned = False
        self._release_font()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
