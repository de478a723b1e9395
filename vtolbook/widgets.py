"""Slider panels for the chapters: a few sliders driving a figure that redraws at once.

The pattern every chapter uses (PROTOCOL convention 3)::

    fig = Figure(figsize=(9, 3.2))               # built once, outside draw()
    ax = fig.subplots()
    ax.set(xlim=(0, 10), ylim=(-1, 1))           # fixed limits: the axes are drawn once
    line, = ax.plot([], [], animated=True)       # what changes on every move
    title = ax.set_title("", animated=True)

    def draw(amplitude=0.5):
        line.set_data(t, amplitude * np.sin(t))
        title.set_text(f"amplitude {amplitude:.2f}")
        return fig

    panel(draw, amplitude=slider("amplitude", 0.5, 0.1, 1.0, 0.05, "m"))

How a move is redrawn (:class:`FigureImage`): the figure's static parts (axes, ticks,
labels, every artist without ``animated=True``) are rendered once with Agg and kept as a
background; on a move only the animated artists are drawn over it (blitting) and the pixels
are encoded as a fast PNG, which replaces the value of an :class:`ipywidgets.Image` in place,
sent as a ``data:`` URL (``format="url"``): the browser then has the new pixels at once,
where raw bytes would make the Image view register a blob URL and fetch it back through
the browser process before the figure could change (see :func:`image_bytes`).
That costs about 1 ms of drawing plus 1 ms of encoding, against 30-40 ms for a full
redraw and ``savefig``. Anything that changes a static part (a limit, a tick, a title that
is not animated, ``ax.cla()``) marks the figure stale, and the next move redraws the
background first: always correct, only slower.

Texts are drawn through :data:`TEXT_CACHE` (:class:`TextCache`): the same pixels as
matplotlib's own Agg path, but a text drawn before costs one blend, a new string renders
only the glyphs not met before, and it is laid out once (matplotlib lays it out twice, to
measure and to draw it) and word by word, so that only its new words (the number) cost
raqm's layout, about 35 µs per character. A mathtext string (``$...$``) takes
matplotlib's path: parsed anew for every new string, several ms.

What makes a panel slow, and the cure:

* **animated texts with mathtext**, or long ones whose many words change: keep mathtext
  out of animated texts (plain text, Unicode: θ, μ, ², −), and the words that do not
  change in one text, so that a move changes only the number;
* **changing a static artist** in ``draw``, e.g. ``set_color`` or ``set_text`` on an
  artist made without ``animated=True``, a limit, a tick: every move is then a full
  redraw (30-160 ms). Create what changes with ``animated=True``;
* **many animated artists**: each costs its Agg draw; a curve of a few hundred points
  costs about 0.1 ms, a text as above.

``benchmarks/slider_redraw.py`` times every chapter's panels and flags those whose moves
were full redraws.

The older form still works: a ``draw`` that updates a figure and calls :func:`show_png`
(or plots with pyplot, or displays something else) is shown in the same panel; a
figure given to :func:`show_png` inside a panel takes the same fast path, fully redrawn.

While a redraw is in flight, further moves of a slider are merged rather than queued:
ipywidgets' front end keeps at most one update per slider on its way to the kernel and
sends only the latest value once the kernel is idle again, and the panel renders
synchronously inside the change callback, so the kernel stays busy exactly as long as the
redraw takes. A held-down arrow key therefore costs one redraw per kernel round trip and
the figure stops within one redraw of the key's release (see ``benchmarks/slider_browser.py``).

Without a kernel (the static HTML book, a notebook opened without running it), the panel
shows its first figure: the panel's display carries a PNG beside the widget view.
"""

from __future__ import annotations

import base64
import inspect
import io
import math
import struct
import traceback
import zlib
from collections import namedtuple
from collections.abc import Callable
from contextlib import contextmanager

import ipywidgets as widgets
import matplotlib
import numpy as np
from IPython.display import Image, display
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg, get_hinting_flag
from matplotlib.figure import Figure, SubFigure
from PIL import Image as PILImage

try:  # ISA-L's deflate (isal): the zlib format, five times faster than zlib's (encode_png)
    from isal import isal_zlib as _deflate
except ImportError:  # pragma: no cover - an environment made before isal was a dependency
    _deflate = zlib

__all__ = ["slider", "int_slider", "panel", "Panel", "FigureImage", "TextCache", "TEXT_CACHE",
           "fast_text_supported", "encode_png", "show_png", "image_bytes"]

#: Resolution of the panels' images (dots per inch); show_png's default as well.
PANEL_DPI = 80


def _style(description: str, unit: str) -> dict:
    label = f"{description} ({unit})" if unit else description
    # one description width for every slider, so the sliders of a panel line up
    return dict(description=label, style={"description_width": "190px"},
                layout=widgets.Layout(width="500px"), continuous_update=True)


def slider(description: str, value: float, min: float, max: float, step: float,
           unit: str = "", readout_format: str = ".3g") -> widgets.FloatSlider:
    """Return a labelled float slider (the unit is shown in the label).

    Raises
    ------
    ValueError
        If ``value`` is outside ``[min, max]`` or ``step`` is not positive.
    """
    if not (min <= value <= max):
        raise ValueError(f"slider {description!r}: value {value} outside [{min}, {max}]")
    if step <= 0:
        raise ValueError(f"slider {description!r}: step must be > 0, got {step}")
    return widgets.FloatSlider(value=value, min=min, max=max, step=step,
                               readout_format=readout_format, **_style(description, unit))


def int_slider(description: str, value: int, min: int, max: int, step: int = 1,
               unit: str = "") -> widgets.IntSlider:
    """Return a labelled integer slider."""
    if not (min <= value <= max):
        raise ValueError(f"slider {description!r}: value {value} outside [{min}, {max}]")
    return widgets.IntSlider(value=value, min=min, max=max, step=step,
                             **_style(description, unit))


# ----------------------------------------------------------------------------- rendering
def fast_text_supported() -> bool:
    """Tell whether this matplotlib has the Agg internals :class:`TextCache` relies on.

    The cache replaces ``RendererAgg.draw_text`` on one renderer and records what the stock
    method hands to the private ``RendererAgg._draw_text_glyphs_and_boxes``; both, and the
    glyph calls it makes (``FT2Font._set_transform``, ``FT2Font._render_glyph``), are those of
    matplotlib 3.11. On any other version the stock path is used.
    """
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.ft2font import FT2Font

    try:
        version = tuple(int(part) for part in matplotlib.__version__.split(".")[:2])
    except ValueError:
        return False
    method = getattr(RendererAgg, "_draw_text_glyphs_and_boxes", None)
    if version != (3, 11) or method is None:
        return False
    if list(inspect.signature(method).parameters) != ["self", "gc", "x", "y", "angle",
                                                      "glyphs", "boxes"]:
        return False
    return all(hasattr(FT2Font, name) for name in ("_set_transform", "_render_glyph",
                                                   "set_size"))


def _merge_runs(pieces):
    """Paste glyph bitmaps ``(buffer, left, top)`` into as few images as stay exact.

    Agg blends each ``draw_text_image`` separately, so two glyphs whose inked pixels overlap
    must stay in separate images (drawn in their order); glyphs that only share blank
    pixels are pasted into one image, which Agg blends to the same pixels in one call.
    Returns ``[(image, left, top)]`` in drawing order (``top``: row, counted downwards).
    """
    pieces = [p for p in pieces if p[0].size and p[0].any()]  # spaces: nothing to blend
    if not pieces:
        return []
    x0 = min(left for _, left, _ in pieces)
    y0 = min(top for _, _, top in pieces)
    x1 = max(left + b.shape[1] for b, left, _ in pieces)
    y1 = max(top + b.shape[0] for b, _, top in pieces)
    runs = []
    image = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
    used = [x1, y1, x0, y0]  # the box of the glyphs pasted into the current image

    def flush():
        if used[0] < used[2]:
            runs.append((image[used[1] - y0:used[3] - y0, used[0] - x0:used[2] - x0].copy(),
                         used[0], used[1]))

    for b, left, top in pieces:
        rows = slice(top - y0, top - y0 + b.shape[0])
        cols = slice(left - x0, left - x0 + b.shape[1])
        view = image[rows, cols]
        # glyphs can overlap only inside the box of those pasted so far; a pixel inked by an
        # earlier glyph and by this one: a new image
        if (left < used[2] and top < used[3] and top + b.shape[0] > used[1] and view.any()
                and np.any((view != 0) & (b != 0))):
            flush()
            image = np.zeros_like(image)
            used[:] = [x1, y1, x0, y0]
            view = image[rows, cols]
        np.maximum(view, b, out=view)
        used[:] = [min(used[0], left), min(used[1], top), max(used[2], left + b.shape[1]),
                   max(used[3], top + b.shape[0])]
    flush()
    return runs


_HINTING_FLAGS: dict = {}


def _hinting_flag():
    # backend_agg.get_hinting_flag() builds its table on every call; TextCache asks often
    setting = matplotlib.rcParams["text.hinting"]
    flag = _HINTING_FLAGS.get(setting)
    if flag is None:
        flag = _HINTING_FLAGS[setting] = get_hinting_flag()
    return flag


#: The characters of the numbers a readout prints; TextCache lays out a word made of them
#: from its characters (TextCache._number).
_NUMERIC = frozenset("0123456789.,+-\u2212e%")

#: A glyph of a layout put together by TextCache (the fields of ft2font.LayoutItem it uses).
_Glyph = namedtuple("_Glyph", "ft_object glyph_index x y")


def _plain_script(s: str) -> bool:
    # Characters laid out left to right, one glyph each, no combining marks: Latin, Greek,
    # Cyrillic, and the punctuation, super/subscripts, arrows and maths symbols blocks.
    # (not the bidirectional controls U+200B-200F, 2028-202F, 2060-206F)
    return all(c < "\u0300" or "\u0370" <= c < "\u0590" or "\u2010" <= c < "\u2028"
               or "\u2030" <= c < "\u2060" or "\u2070" <= c < "\u2300" for c in s)


class TextCache:
    """Cache what Agg renders for text, so that an unchanged text costs one blend.

    Installed on a ``RendererAgg`` (:meth:`install`), it answers the renderer's
    ``draw_text`` and ``get_text_width_height_descent`` from levels keyed on everything
    the stock rendering depends on:

    * **texts**: the string, its font properties, angle, position, antialiasing and the
      renderer's dpi and height give the finished bitmaps (one per run of glyphs whose inked
      pixels do not overlap), blended with the text's current colour and clip;
    * **layouts**: the same without the position give the glyphs (font, size, index, offset)
      and rule boxes that the stock ``draw_text`` (or mathtext) laid out, so a text that
      only moved is not laid out again;
    * **glyphs**: font, size, glyph index, transform and the glyph origin's fraction of a
      pixel (1/64) give the FreeType bitmap, so a new string renders only glyphs not seen at
      that sub-pixel offset before;
    * **shapes**: a plain string's raqm layout, shared by its metrics and its drawing, and
      put together from its words' layouts where that is exact (:meth:`_compose`), and a
      number from its characters' (:meth:`_number`), so that a title whose number changed
      lays nothing out anew.

    The pixels are those of the stock path: FreeType renders a glyph translated by a whole
    number of pixels as the same bitmap shifted, and glyphs are pasted into one image only
    where their inked pixels do not overlap, and a layout made of words equals the whole
    string's where no character beside a space kerns with it, a number's where no two of its
    neighbouring characters kern or change together (see ``tests/test_widgets.py``,
    which compares pixels, metrics and layouts with the stock ones). TeX text
    (``usetex``) and text with font features or a language set take the stock path.

    Parameters
    ----------
    max_entries : int, optional
        Each level is emptied when it holds more entries than this.

    Attributes
    ----------
    hits, misses : int
        Texts drawn from the first level, and texts that were laid out or rendered.
    """

    def __init__(self, max_entries: int = 4096):
        if max_entries < 1:
            raise ValueError(f"max_entries must be >= 1, got {max_entries}")
        self.max_entries = max_entries
        self._texts: dict = {}
        self._layouts: dict = {}
        self._glyphs: dict = {}
        self._shaped: dict = {}
        self._extents: dict = {}
        self._safe: dict = {}
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        """Forget every cached text, layout and glyph."""
        self._texts.clear()
        self._layouts.clear()
        self._glyphs.clear()
        self._shaped.clear()
        self._extents.clear()
        self._safe.clear()

    def install(self, renderer) -> None:
        """Make ``renderer`` (a ``RendererAgg``) draw its texts through this cache."""
        if renderer.__dict__.get("_vtolbook_text_cache") is self:
            return
        stock = type(renderer).draw_text.__get__(renderer)
        cache = self

        stock_metrics = type(renderer).get_text_width_height_descent.__get__(renderer)

        def draw_text(gc, x, y, s, prop, angle, ismath=False, mtext=None):
            cache.draw_text(renderer, stock, gc, x, y, s, prop, angle, ismath, mtext)

        def get_text_width_height_descent(s, prop, ismath):
            return cache.text_metrics(renderer, stock_metrics, s, prop, ismath)
        renderer.draw_text = draw_text
        renderer.get_text_width_height_descent = get_text_width_height_descent
        renderer._vtolbook_text_cache = self

    @staticmethod
    def uninstall(renderer) -> None:
        """Give ``renderer`` its stock ``draw_text`` and text metrics back."""
        renderer.__dict__.pop("draw_text", None)
        renderer.__dict__.pop("get_text_width_height_descent", None)
        renderer.__dict__.pop("_vtolbook_text_cache", None)

    def _store(self, level: dict, key, value):
        if len(level) >= self.max_entries:
            level.clear()
        level[key] = value
        return value

    def draw_text(self, renderer, stock, gc, x, y, s, prop, angle, ismath, mtext) -> None:
        """Draw a text as ``stock`` (the renderer's own ``draw_text``) would, from the cache."""
        if ismath == "TeX":
            return stock(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        antialiased = bool(gc.get_antialiased())
        layout_key = (s, bool(ismath), type(prop), tuple(prop.__dict__.items()), float(angle),
                      renderer.dpi, antialiased, _hinting_flag(),
                      matplotlib.rcParams["mathtext.default"],
                      None if features is None else tuple(features),
                      language if language is None or isinstance(language, str)
                      else tuple(language))
        text_key = (layout_key, float(x), float(y), renderer.height)
        runs = self._texts.get(text_key)
        if runs is None:
            self.misses += 1
            ops = self._layouts.get(layout_key)
            if ops is None and not ismath and features is None and language is None:
                # what the stock draw_text of matplotlib 3.11 renders, from the shaping
                # that measured the text
                shaped = self._shape(renderer, s, prop)
                ops = ((0.0, 0.0, angle, tuple(
                    (item.ft_object, shaped[1], item.glyph_index, 0, 1, item.x, item.y)
                    for item in shaped[2]), ()),)
            if ops is None:
                ops = self._layout(renderer, stock, gc, x, y, s, prop, angle, ismath, mtext)
                if ops is None:
                    return  # drawn the stock way (not the calls this cache knows)
                self._store(self._layouts, layout_key, ops)
            runs = self._store(self._texts, text_key,
                               [self._render(renderer, x + dx, y + dy, op_angle, glyphs,
                                             antialiased) + (boxes,)
                                for dx, dy, op_angle, glyphs, boxes in ops])
        else:
            self.hits += 1
        from matplotlib.backends.backend_agg import RendererAgg
        for images, (bx, by, box_angle), boxes in runs:
            for image, left, top in images:
                renderer._renderer.draw_text_image(image, left, top + image.shape[0], 0, gc)
            if boxes:  # mathtext's rules (fraction bars): drawn by the stock code
                RendererAgg._draw_text_glyphs_and_boxes(renderer, gc, bx, by, box_angle,
                                                        (), boxes)

    def _shape(self, renderer, s, prop, compose=True):
        # The font, size and raqm layout of a plain string, as RendererAgg.draw_text (and
        # the metrics below) compute them, kept for the next call with the same string. A
        # string of several words is put together from its words' layouts (see _compose).
        key = (s, type(prop), tuple(prop.__dict__.items()), renderer.dpi, _hinting_flag())
        shaped = self._shaped.get(key)
        if shaped is None:
            font = renderer._prepare_font(prop)
            size = prop.get_size_in_points()
            items = None
            if compose and " " in s.strip(" ") and _plain_script(s):
                items = self._compose(renderer, font, size, s, prop)
            elif compose:
                items = self._number(renderer, font, size, s, prop)
            if items is None:
                font = renderer._prepare_font(prop)  # the words' layouts cleared it
                items = tuple(font._layout(s, flags=_hinting_flag()))
            shaped = self._store(self._shaped, key, (font, size, items))
        return shaped

    def _advance(self, renderer, font, size, item):
        # (y_min, y_max, advance) of a laid-out glyph, 26.6 fixed point, as set_text sees it
        load_flags = _hinting_flag()
        key = (item.ft_object, size, renderer.dpi, item.glyph_index, load_flags)
        extent = self._extents.get(key)
        if extent is None:
            font.set_size(size, renderer.dpi)  # the fallback fonts' sizes with it
            glyph = item.ft_object.load_glyph(item.glyph_index, load_flags)
            extent = self._store(self._extents, key,
                                 (glyph.bbox[1], glyph.bbox[3], glyph.horiAdvance))
        return extent

    def _pair_safe(self, renderer, font, size, a, b, prop):
        # Whether the characters a and b side by side are laid out as each alone: one glyph
        # each (none missing, no vertical offset), no kerning or substitution between them.
        key = (a, b, type(prop), tuple(prop.__dict__.items()), renderer.dpi, _hinting_flag())
        safe = self._safe.get(key)
        if safe is None:
            first = self._shape(renderer, a, prop, compose=False)[2]
            second = self._shape(renderer, b, prop, compose=False)[2]
            safe = len(first) == 1 and len(second) == 1 and all(
                it.glyph_index != 0 and it.y == 0 for it in first + second)
            if safe:
                pair = self._shape(renderer, a + b, prop, compose=False)[2]
                end = first[0].x + self._advance(renderer, font, size, first[0])[2] / 64
                safe = ([(it.ft_object, it.glyph_index, it.x, it.y) for it in pair]
                        == [(first[0].ft_object, first[0].glyph_index, first[0].x, 0),
                            (second[0].ft_object, second[0].glyph_index, end + second[0].x, 0)])
            self._safe[key] = safe
        return safe

    def _space_safe(self, renderer, font, size, c, prop):
        # Whether a space next to the character c is laid out as if each stood alone (one
        # look-up per word of a string: the two pairs' answer is kept under c alone).
        if not c:
            return True
        key = (c, type(prop), tuple(prop.__dict__.items()), renderer.dpi, _hinting_flag())
        safe = self._safe.get(key)
        if safe is None:
            safe = self._safe[key] = (self._pair_safe(renderer, font, size, c, " ", prop)
                                      and self._pair_safe(renderer, font, size, " ", c, prop))
        return safe

    def _number(self, renderer, font, size, word, prop):
        # A number's layout put together from its characters' (cached) layouts, exact where
        # no two neighbours kern or change beside each other (_pair_safe, once per pair): a
        # slider's readout prints a new number on every move, and raqm lays a word out in
        # about 40 us a character. None for any other word, or a pair that is not safe.
        if len(word) < 2 or not _NUMERIC.issuperset(word) or not all(
                self._pair_safe(renderer, font, size, a, b, prop)
                for a, b in zip(word[:-1], word[1:], strict=True)):
            return None
        items, pen = [], 0.0
        for c in word:
            (it,) = self._shape(renderer, c, prop, compose=False)[2]
            items.append(_Glyph(it.ft_object, it.glyph_index, pen + it.x, 0.0))
            pen = items[-1].x + self._advance(renderer, font, size, it)[2] / 64
        return tuple(items)

    def _compose(self, renderer, font, size, s, prop):
        # Lay a string out word by word: each word's raqm layout (cached: on a slider move
        # most words of a title are the same), one space glyph between words. Exact where no
        # character next to a space kerns with it or changes beside it (checked once per
        # character, _space_safe); otherwise None, and the string is laid out whole.
        space = self._shape(renderer, " ", prop, compose=False)[2]
        if len(space) != 1:
            return None
        space_advance = self._advance(renderer, font, size, space[0])[2] / 64
        words = s.split(" ")
        items, pen = [], 0.0
        for k, word in enumerate(words):
            if k:
                if not (self._space_safe(renderer, font, size, words[k - 1][-1:], prop)
                        and self._space_safe(renderer, font, size, word[:1], prop)):
                    return None
                items.append(_Glyph(space[0].ft_object, space[0].glyph_index, pen, 0.0))
                pen += space_advance
            if word:
                laid = (self._number(renderer, font, size, word, prop)
                        or self._shape(renderer, word, prop, compose=False)[2])
                if not laid or any(it.glyph_index == 0 or it.y != 0 for it in laid):
                    return None
                items.extend(_Glyph(it.ft_object, it.glyph_index, pen + it.x, 0.0)
                             for it in laid)
                pen = items[-1].x + self._advance(renderer, font, size, laid[-1])[2] / 64
        return tuple(items)

    def text_metrics(self, renderer, stock, s, prop, ismath):
        """Return a text's width, height and descent (pixels), as ``stock`` computes them.

        ``stock`` is the renderer's own ``get_text_width_height_descent``.

        For a plain string in a left-to-right script the metrics are taken from the same
        raqm layout that draws the text (matplotlib lays it out once to measure it and again
        to draw it): the width is the pen's advance, height and descent come from the
        glyphs' vertical extents, as ``FT2Font.set_text`` computes them. Mathtext, TeX,
        strings with a missing glyph, a vertical offset or another script take the stock
        path.
        """
        if ismath or not s or not _plain_script(s):
            return stock(s, prop, ismath)
        font, size, items = self._shape(renderer, s, prop)
        y_min, y_max = 32000, -32000  # 26.6 fixed point, as FreeType's bbox
        advance = 0.0
        for item in items:
            if item.glyph_index == 0 or item.y != 0:
                return stock(s, prop, ismath)  # a missing glyph (set_text skips it), a mark
            extent = self._advance(renderer, font, size, item)
            y_min, y_max = min(y_min, extent[0]), max(y_max, extent[1])
            advance = item.x + extent[2] / 64
        if y_min > y_max:
            y_min = y_max = 0
        return advance, (y_max - y_min) / 64, -y_min / 64

    @staticmethod
    def _layout(renderer, stock, gc, x, y, s, prop, angle, ismath, mtext):
        # Let the stock draw_text lay the text out, and record the glyphs it would render.
        calls = []

        def record(gc_, x_, y_, angle_, glyphs, boxes):
            calls.append((x_ - x, y_ - y, angle_, tuple(glyphs), tuple(boxes)))
        renderer._draw_text_glyphs_and_boxes = record
        try:
            stock(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        finally:
            del renderer._draw_text_glyphs_and_boxes
        if not calls:  # this draw_text did not go through the glyph method: stock again
            stock(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
            return None
        return tuple(calls)

    def _render(self, renderer, x, y, angle, glyphs, antialiased):
        # The glyph loop of RendererAgg._draw_text_glyphs_and_boxes (matplotlib 3.11), with
        # FreeType's bitmaps cached by sub-pixel origin; returns (runs, box origin).
        from matplotlib.ft2font import RenderMode

        cos = math.cos(math.radians(angle))
        sin = math.sin(math.radians(angle))
        load_flags = _hinting_flag()
        mode = RenderMode.NORMAL if antialiased else RenderMode.MONO
        height = renderer.height
        pieces = []
        for font, size, glyph_index, slant, extend, dx, dy in glyphs:
            px = round(0x40 * (x + dx * cos - dy * sin))
            py = round(0x40 * (height - y + dx * sin + dy * cos))  # FreeType's y is upwards
            key = (font, size, renderer.dpi, glyph_index, slant, extend, angle,
                   px & 63, py & 63, load_flags, antialiased)
            glyph = self._glyphs.get(key)
            if glyph is None:
                font.set_size(size, renderer.dpi)
                font._set_transform(
                    (0x10000 * np.array([[cos, -sin], [sin, cos]])
                     @ [[extend, extend * slant], [0, 1]]).round().astype(int),
                    [px & 63, py & 63])
                bitmap = font._render_glyph(glyph_index, load_flags, mode)
                buffer = np.array(bitmap.buffer, dtype=np.uint8, copy=True)
                if not antialiased:
                    buffer *= 0xff
                glyph = self._store(self._glyphs, key, (buffer, bitmap.left, bitmap.top))
            buffer, left, top = glyph
            # whole pixels of the origin shift the bitmap; the top row counts downwards
            pieces.append((buffer, left + (px >> 6), int(height) - (top + (py >> 6))))
        return _merge_runs(pieces), (x, y, angle)


#: The text cache every :class:`FigureImage` draws through (see :class:`TextCache`).
TEXT_CACHE = TextCache()
#: Whether this matplotlib has what :class:`TextCache` relies on (matplotlib 3.11).
_FAST_TEXT = fast_text_supported()



def _has_animated_ancestor(artist: Artist, fig: Figure) -> bool:
    # An animated Axes (or subfigure) is blitted whole, its children with it.
    parent = getattr(artist, "axes", None)
    if parent is not None and parent is not artist and parent.get_animated():
        return True
    sub = artist.get_figure(root=False) if hasattr(artist, "get_figure") else None
    while isinstance(sub, SubFigure) and sub is not artist:
        if sub.get_animated():
            return True
        sub = sub.get_figure(root=False)
    return False


class FigureImage:
    """Render a matplotlib figure to image bytes, blitting its animated artists.

    The first :meth:`render`, and every one after the figure became stale, draws the whole
    figure with Agg except the artists created with ``animated=True`` (matplotlib leaves
    those out of a normal draw) and keeps those pixels as the background. Every render then
    restores the background, draws the animated artists over it in z-order, and encodes the
    pixels. Changing an animated artist does not make the figure stale (matplotlib does not
    propagate ``stale`` from animated artists), changing anything else does.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure. It gets an Agg canvas if it has none (a ``Figure()`` made without
        pyplot); its ``dpi`` is set to ``dpi``.
    dpi : float, optional
        Resolution of the image, dots per inch.
    fmt : {"png", "jpeg"}, optional
        Image format. PNG (the default) is lossless (see :func:`encode_png`); JPEG is
        cheaper to encode but blurs thin lines.
    text_cache : TextCache or None, optional
        Draw the figure's texts through this cache (by default the shared
        :data:`TEXT_CACHE`): the same pixels as the stock Agg path, about ten times cheaper
        for a text drawn before. None, or a matplotlib other than 3.11
        (:func:`fast_text_supported`), draws them the stock way.

    Attributes
    ----------
    full_draws, blits : int
        How many renders redrew the whole figure, and how many only blitted.
    """

    def __init__(self, fig: Figure, dpi: float = PANEL_DPI, fmt: str = "png",
                 text_cache: TextCache | None | str = "shared"):
        if not isinstance(fig, Figure):
            raise TypeError("FigureImage needs a matplotlib.figure.Figure, "
                            f"got {type(fig).__name__}")
        if fmt not in ("png", "jpeg"):
            raise ValueError(f"fmt must be 'png' or 'jpeg', got {fmt!r}")
        if not dpi > 0:
            raise ValueError(f"dpi must be > 0, got {dpi}")
        if isinstance(text_cache, str) and text_cache == "shared":
            text_cache = TEXT_CACHE
        if text_cache is not None and not isinstance(text_cache, TextCache):
            raise TypeError("text_cache must be a TextCache or None, "
                            f"got {type(text_cache).__name__}")
        self.fig = fig
        self.fmt = fmt
        self.text_cache = text_cache if _FAST_TEXT else None
        if not isinstance(fig.canvas, FigureCanvasAgg):
            FigureCanvasAgg(fig)
        if fig.dpi != dpi:
            fig.set_dpi(dpi)
        self._background = None
        self._size: tuple[int, int] | None = None
        self._animated: list[Artist] = []
        self._alpha = False
        self.full_draws = 0
        self.blits = 0

    @property
    def size(self) -> tuple[int, int]:
        """Width and height of the image in pixels (after the first render)."""
        if self._size is None:
            raise RuntimeError("FigureImage.size is known after the first render()")
        return self._size

    def needs_full_draw(self) -> bool:
        """Tell whether the next :meth:`render` redraws the background."""
        canvas = self.fig.canvas
        return (self._background is None or self.fig.stale
                or canvas.get_width_height(physical=True) != self._size)

    def _draw_background(self) -> None:
        fig = self.fig
        canvas = fig.canvas
        canvas.draw()  # Agg: everything but the animated artists
        self._size = canvas.get_width_height(physical=True)
        self._background = canvas.copy_from_bbox(fig.bbox)
        animated = [a for a in fig.findobj(lambda a: a.get_animated(), include_self=False)
                    if not _has_animated_ancestor(a, fig)]
        # draw order of a full draw: by z-order, ties in the order the figure holds them
        self._animated = sorted(animated, key=lambda a: a.get_zorder())
        # RGB suffices unless the figure's background lets something through
        self._alpha = not (fig.patch.get_visible() and fig.patch.get_facecolor()[3] == 1.0)
        self.full_draws += 1

    def draw(self) -> None:
        """Bring the canvas's pixels up to date (background if stale, then the animated artists)."""
        fig = self.fig
        renderer = fig.canvas.get_renderer()  # the one canvas.draw() will use
        if self.text_cache is not None:
            self.text_cache.install(renderer)
        if self.needs_full_draw():
            self._draw_background()
        else:
            fig.canvas.restore_region(self._background)
            self.blits += 1
        renderer = fig.canvas.get_renderer()
        for artist in self._animated:
            artist.draw(renderer)
        # An animated artist whose properties were set may have marked itself stale; the
        # figure was drawn, so only a real change after this point counts.
        fig.stale = False

    def rgba(self) -> np.ndarray:
        """Return the current pixels as a (height, width, 4) uint8 array (a copy)."""
        return np.array(self.fig.canvas.buffer_rgba())

    def render(self) -> bytes:
        """Draw (see :meth:`draw`) and return the encoded image."""
        self.draw()
        return self.encode()

    def encode(self) -> bytes:
        """Encode the canvas's current pixels (see :func:`encode_png`)."""
        pixels = np.asarray(self.fig.canvas.buffer_rgba())
        if self.fmt == "png":
            return encode_png(pixels, alpha=self._alpha)
        img = PILImage.frombuffer("RGBA", self._size, pixels, "raw", "RGBA", 0, 1)
        buf = io.BytesIO()
        img.convert("RGB").save(buf, format="JPEG", quality=90)
        return buf.getvalue()


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind))))


def encode_png(pixels: np.ndarray, alpha: bool = False, level: int = 1) -> bytes:
    """Encode an RGBA image (as Agg renders it) as a PNG, fast.

    Every row is stored unfiltered and the data is deflated by ISA-L (the ``isal``
    package) at ``level``: for a figure's flat colours that is as small as Pillow's adaptive
    filtering within a few kB, at a fraction of its time (about 2 ms against 15 ms for a
    720 x 256 image with zlib's deflate; PNG's "up" filter or zlib's RLE strategy were
    measured no faster). ISA-L's level 1 deflates a 880 x 464 panel in 1.3 ms where zlib's
    takes 6.6 ms (load average 13), to within 1 % of the size.

    Parameters
    ----------
    pixels : numpy.ndarray
        ``(height, width, 4)`` uint8 array, non-premultiplied RGBA.
    alpha : bool, optional
        Keep the alpha channel; by default the image is stored as RGB (a figure with an
        opaque background has nothing in it).
    level : int, optional
        Deflate level, 0-3 (ISA-L's levels: 0 fastest, 3 smallest).
    """
    if level not in (0, 1, 2, 3):
        raise ValueError(f"level must be 0, 1, 2 or 3 (ISA-L's deflate levels), got {level!r}")
    pixels = np.asarray(pixels)
    if pixels.ndim != 3 or pixels.shape[2] != 4 or pixels.dtype != np.uint8:
        raise ValueError(f"encode_png needs a (height, width, 4) uint8 array, got shape "
                         f"{pixels.shape} of {pixels.dtype}")
    height, width, _ = pixels.shape
    channels = 4 if alpha else 3
    rows = np.empty((height, 1 + channels * width), dtype=np.uint8)
    rows[:, 0] = 0  # filter byte 0: none
    # one channel at a time: numpy copies a strided plane about six times faster than the
    # (height, width, 3) block (0.2 ms against 1.3 ms for 720 x 256)
    view = rows[:, 1:].reshape(height, width, channels)
    for channel in range(channels):
        view[:, :, channel] = pixels[:, :, channel]
    header = struct.pack(">IIBBBBB", width, height, 8, 6 if alpha else 2, 0, 0, 0)
    return b"".join([b"\x89PNG\r\n\x1a\n", _png_chunk(b"IHDR", header),
                     _png_chunk(b"IDAT", _deflate.compress(rows.data, level)),
                     _png_chunk(b"IEND", b"")])


# --------------------------------------------------------------------------------- panels

#: The panel whose draw function is running (show_png hands its figure to it).
_current_panel: Panel | None = None


@contextmanager
def _drawing(panel_: Panel):
    global _current_panel
    outer, _current_panel = _current_panel, panel_
    try:
        yield
    finally:
        _current_panel = outer


class Panel(widgets.VBox):
    """Sliders above a figure that a draw function redraws on every change.

    Made by :func:`panel` (see there). Children: a ``VBox`` of the controls, the image,
    and an output area for anything else ``draw`` displays or prints (and for the
    traceback when a redraw fails).

    Attributes
    ----------
    image : ipywidgets.Image
        The figure, replaced in place on every move.
    out : ipywidgets.Output
        What ``draw`` displayed or printed besides the figure.
    renders : int
        How many times ``draw`` ran.
    """

    def __init__(self, draw: Callable[..., object], controls: dict[str, widgets.ValueWidget],
                 dpi: float = PANEL_DPI, fmt: str = "png"):
        self._draw = draw
        self._controls = controls
        self._dpi = dpi
        self._fmt = fmt
        self._transport = "data"
        self._images: dict[int, FigureImage] = {}
        self._shown: list[Figure] = []
        self._busy = False
        self._pending = False
        self.renders = 0
        self.image = widgets.Image(format=fmt, layout=widgets.Layout(display="none"))
        self.out = widgets.Output()
        super().__init__([widgets.VBox(list(controls.values())), self.image, self.out])
        self.add_class("vtolbook-panel")
        self._first_png: bytes | None = None
        self._update(first=True)
        for control in controls.values():
            control.observe(self._on_change, names="value")

    def _send_image(self, encoded: bytes) -> None:
        if self._transport == "data":
            with self.image.hold_sync():
                self.image.format = "url"
                self.image.value = (f"data:image/{self._fmt};base64,".encode("ascii")
                                    + base64.b64encode(encoded))
        else:
            with self.image.hold_sync():
                self.image.format = self._fmt
                self.image.value = encoded

    # What show_png calls when it runs inside this panel's draw.
    def _show(self, fig: Figure) -> None:
        if all(f is not fig for f in self._shown):
            self._shown.append(fig)

    def _image_of(self, fig: Figure) -> FigureImage:
        key = id(fig)
        renderer = self._images.get(key)
        if renderer is None or renderer.fig is not fig:
            renderer = self._images[key] = FigureImage(fig, dpi=self._dpi, fmt=self._fmt)
        return renderer

    def _on_change(self, change) -> None:
        # Re-entrant calls (draw that yields to the event loop) only mark a redraw pending.
        if self._busy:
            self._pending = True
            return
        self._busy = True
        try:
            while True:
                self._pending = False
                self._update(first=False)
                if not self._pending:
                    break
        finally:
            self._busy = False

    def values(self) -> dict[str, object]:
        """Return the controls' current values, by the keyword ``draw`` takes."""
        return {name: c.value for name, c in self._controls.items()}

    def _update(self, first: bool) -> None:
        from IPython.utils.capture import capture_output
        from ipywidgets.widgets.interaction import show_inline_matplotlib_plots

        self._shown = []
        self.renders += 1
        result = error = None
        with capture_output(display=True) as captured, _drawing(self):
            try:
                result = self._draw(**self.values())
                show_inline_matplotlib_plots()  # pyplot figures of an old-style draw
            except Exception as exc:
                if first:
                    raise  # a panel that cannot draw its first figure fails its cell
                error = exc
        figures = list(self._shown)
        if isinstance(result, Figure) and all(f is not result for f in figures):
            figures.insert(0, result)
        if figures and error is None:
            renderer = self._image_of(figures[0])
            encoded = renderer.render()
            self._send_image(encoded)
            if first:
                self._first_png = encoded
            if self.image.layout.display == "none":  # the first figure shown
                self.image.layout = widgets.Layout(width=f"{renderer.size[0]}px")
        outputs = self._outputs(captured, extra=figures[1:] if error is None else [],
                                error=error)
        if outputs or self.out.outputs:
            self.out.outputs = outputs

    def _outputs(self, captured, extra, error) -> tuple:
        outputs = []
        for name, text in (("stdout", captured.stdout), ("stderr", captured.stderr)):
            if text:
                outputs.append({"output_type": "stream", "name": name, "text": text})
        for out in captured.outputs:
            outputs.append({"output_type": "display_data", "data": out.data,
                            "metadata": out.metadata or {}})
        for fig in extra:  # further figures given to show_png: full PNGs
            png = self._image_of(fig).render()
            outputs.append({"output_type": "display_data", "metadata": {},
                            "data": {"image/png": base64.b64encode(png).decode("ascii"),
                                     "text/plain": repr(fig)}})
        if error is not None:
            outputs.append({"output_type": "error", "ename": type(error).__name__,
                            "evalue": str(error),
                            "traceback": traceback.format_exception(error)})
        return tuple(outputs)

    def _repr_mimebundle_(self, **kwargs):
        bundle = super()._repr_mimebundle_(**kwargs)
        data = bundle if not isinstance(bundle, tuple) else bundle[0]
        if self._first_png is not None:
            # Shown where no widget can run: the static book, a notebook without its kernel.
            data["image/png"] = base64.b64encode(self._first_png).decode("ascii")
        return bundle


def panel(draw: Callable[..., object], **controls: widgets.ValueWidget) -> Panel:
    """Return sliders above a figure that ``draw(**values)`` redraws on every change.

    Parameters
    ----------
    draw : callable
        Called with one keyword argument per control, once when the panel is made and
        again on every change. The fast form updates a ``matplotlib.figure.Figure`` built
        once outside ``draw`` and **returns it**: the artists that change on every move
        are created with ``animated=True`` and only they are redrawn (see the module's
        docstring). The older form updates a figure and calls :func:`show_png` (or
        displays anything) and returns None.
    **controls : ipywidgets widgets
        The sliders (or other value widgets), by the keyword ``draw`` expects.

    Returns
    -------
    Panel
        A ``VBox``: the controls (``children[0]``), the figure as an image updated in place,
        and an output area for anything else ``draw`` shows.

    Raises
    ------
    ValueError
        If no control is given.
    Exception
        Whatever ``draw`` raises on the first draw (a failure on a later move is shown
        in the panel instead).
    """
    if not controls:
        raise ValueError("panel() needs at least one control")
    for name, control in controls.items():
        if not isinstance(control, widgets.ValueWidget):
            raise TypeError(f"panel(): control {name!r} is a {type(control).__name__}, "
                            "not a value widget (use slider() or int_slider())")
    return Panel(draw, controls)


def image_bytes(image: widgets.Image) -> bytes:
    """Return the encoded image (PNG or JPEG bytes) an ``ipywidgets.Image`` shows.

    A panel sends its figure as a ``data:`` URL (``format="url"``, see :class:`Panel`);
    other images hold the encoded bytes themselves.

    Raises
    ------
    ValueError
        If the image shows a URL that is not a base64 ``data:`` URL (nothing to decode).
    """
    value = bytes(image.value)
    if image.format != "url":
        return value
    head, sep, data = value.partition(b",")
    if not (head.startswith(b"data:image/") and head.endswith(b";base64") and sep):
        raise ValueError(f"image shows the URL {value[:60]!r}..., not a base64 data: URL")
    return base64.b64decode(data)


def show_png(fig: Figure, dpi: float = PANEL_DPI) -> None:
    """Display a matplotlib figure as one PNG at its own size.

    Inside a panel's ``draw``, the figure is handed to the panel instead, which redraws
    it in place (blitting its animated artists, if any). Elsewhere it is displayed as one
    PNG, cheaper than ``display(fig)`` (no tight bounding box, no second rendering).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (a ``matplotlib.figure.Figure`` made without pyplot is not shown
        a second time by the inline backend).
    dpi : float, optional
        Resolution of the PNG.
    """
    if _current_panel is not None:
        _current_panel._show(fig)
        return
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    display(Image(buf.getvalue()))
