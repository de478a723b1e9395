"""The slider panels' renderer: blitting equals a full draw, stale detection, coalescing,
and the text cache draws the stock pixels."""

import base64
import io

import ipywidgets as widgets
import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image as PILImage

import vtolbook.widgets as vw
from vtolbook.widgets import (
    FigureImage,
    Panel,
    TextCache,
    encode_png,
    fast_text_supported,
    image_bytes,
    panel,
    show_png,
    slider,
)

T = np.linspace(0.0, 10.0, 400)


def two_axes_figure(animated: bool):
    """A panel-like figure: static curve and grid, a moving curve, marker and title."""
    fig = Figure(figsize=(6, 2.5))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.2, top=0.85, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(T, np.cos(T), color="0.6", ls="--")
    ax1.grid(alpha=0.4)
    ax1.set(xlim=(0, 10), ylim=(-2, 2), xlabel="t (s)")
    ax2.set(xlim=(-1, 1), ylim=(-1, 1))
    moving = ax1.plot([], [], color="C0", lw=2, animated=animated)[0]
    mark = ax2.plot([], [], "x", ms=12, mew=2, color="C3", animated=animated)[0]
    title = ax1.set_title("", animated=animated)
    artists = (moving, mark, title)
    return fig, artists


def update(artists, a):
    moving, mark, title = artists
    moving.set_data(T, a * np.sin(T))
    mark.set_data([a / 2], [-a / 3])
    title.set_text(f"a = {a:.2f}")


def full_draw_rgba(a) -> np.ndarray:
    """The same figure with nothing animated, drawn whole (what savefig would draw)."""
    fig, artists = two_axes_figure(animated=False)
    FigureImage(fig)                      # the same canvas and dpi
    update(artists, a)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def decode(png: bytes) -> np.ndarray:
    return np.asarray(PILImage.open(io.BytesIO(png)).convert("RGBA"))


def assert_nearly_equal(image, ref):
    """Equal but where an animated artist crosses a static one drawn above it in a full draw.

    Blitting draws the animated artists over the whole background, so where the moving
    curve crosses a spine (z-order 2.5, above lines) the curve wins; elsewhere the pixels
    are the same.
    """
    assert image.shape == ref.shape
    differs = np.abs(image.astype(int) - ref.astype(int)).max(axis=2) > 2
    assert differs.mean() < 2e-4, f"{differs.sum()} pixels differ"


@pytest.mark.parametrize("a", [0.3, 1.7])
def test_blit_equals_full_draw(a):
    fig, artists = two_axes_figure(animated=True)
    img = FigureImage(fig)
    update(artists, 1.0)
    img.render()                          # background + first values
    update(artists, a)
    png = img.render()                    # blitted over the cached background
    assert (img.full_draws, img.blits) == (1, 1)
    blit = decode(png)
    ref = full_draw_rgba(a)
    assert blit.shape == ref.shape == (200, 480, 4)
    assert_nearly_equal(blit, ref)
    # and the animated artists really are in the picture: without them it differs a lot
    empty = decode(FigureImage(two_axes_figure(animated=True)[0]).render())
    assert np.abs(empty.astype(int) - ref.astype(int)).max() > 100


def test_static_change_redraws_background():
    fig, artists = two_axes_figure(animated=True)
    ax1 = fig.axes[0]
    img = FigureImage(fig)
    update(artists, 1.0)
    img.render()
    for a in (0.5, 0.7, 0.9):             # animated changes only: blits
        update(artists, a)
        assert not img.needs_full_draw()
        img.render()
    assert (img.full_draws, img.blits) == (1, 3)
    ax1.set_ylim(-3, 3)                   # a static change: the figure is stale
    assert fig.stale and img.needs_full_draw()
    png = img.render()
    assert img.full_draws == 2 and not img.needs_full_draw()
    ref_fig, ref_artists = two_axes_figure(animated=False)
    ref_fig.axes[0].set_ylim(-3, 3)
    update(ref_artists, 0.9)
    FigureImage(ref_fig)
    ref_fig.canvas.draw()
    ref = np.asarray(ref_fig.canvas.buffer_rgba())
    assert_nearly_equal(decode(png), ref)
    # a new artist and cla() make it stale too
    ax1.axhline(0.5)
    assert img.needs_full_draw()
    img.render()
    ax1.cla()
    assert img.needs_full_draw()


def test_animated_artist_added_later_is_drawn():
    fig, artists = two_axes_figure(animated=True)
    img = FigureImage(fig)
    update(artists, 1.0)
    before = decode(img.render())
    extra = fig.axes[1].plot([-0.5, 0.5], [0.5, 0.5], lw=4, color="k", animated=True)[0]
    assert img.needs_full_draw()         # adding the artist touched the axes
    after = decode(img.render())
    assert np.abs(after.astype(int) - before.astype(int)).max() > 100
    extra.set_visible(False)
    hidden = decode(img.render())
    assert np.abs(hidden.astype(int) - before.astype(int)).max() <= 2


def test_figure_image_rejects_bad_input():
    with pytest.raises(TypeError, match="Figure"):
        FigureImage("not a figure")
    with pytest.raises(ValueError, match="fmt"):
        FigureImage(Figure(), fmt="gif")
    with pytest.raises(ValueError, match="dpi"):
        FigureImage(Figure(), dpi=0)
    with pytest.raises(RuntimeError, match="first render"):
        _ = FigureImage(Figure()).size


def test_jpeg_and_size():
    fig, artists = two_axes_figure(animated=True)
    img = FigureImage(fig, dpi=50, fmt="jpeg")
    update(artists, 1.0)
    data = img.render()
    assert data[:2] == b"\xff\xd8" and img.size == (300, 125)


def returned_figure_panel():
    fig, artists = two_axes_figure(animated=True)
    seen = []

    def draw(a=1.0):
        seen.append(a)
        update(artists, a)
        return fig

    box = panel(draw, a=slider("a", 1.0, 0.0, 2.0, 0.1))
    return box, seen


def test_panel_returned_figure_updates_image_in_place():
    box, seen = returned_figure_panel()
    assert isinstance(box, Panel) and isinstance(box, widgets.VBox)
    # sent as a data: URL (the browser shows it without a blob URL's round trips)
    assert box.image.format == "url" and bytes(box.image.value).startswith(
        b"data:image/png;base64,")
    first = image_bytes(box.image)
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and seen == [1.0]
    a = box.children[0].children[0]
    a.value = 1.5
    assert seen[-1] == pytest.approx(1.5) and image_bytes(box.image) != first
    renderer = next(iter(box._images.values()))
    assert (renderer.full_draws, renderer.blits) == (1, 1)
    assert box.out.outputs == ()
    # the static fallback: the first figure as a PNG beside the widget view
    bundle = box._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert base64.b64decode(bundle["image/png"]) == first


def test_image_bytes_of_binary_and_data_url_images():
    png = encode_png(np.zeros((2, 3, 4), dtype=np.uint8))
    assert image_bytes(widgets.Image(value=png, format="png")) == png
    url = b"data:image/png;base64," + base64.b64encode(png)
    assert image_bytes(widgets.Image(value=url, format="url")) == png
    with pytest.raises(ValueError, match="not a base64 data: URL"):
        image_bytes(widgets.Image(value=b"https://example.org/a.png", format="url"))


def test_panel_coalesces_changes_that_arrive_during_a_redraw():
    # Changes that arrive while draw runs (here: made by draw itself, as a kernel that
    # processed queued messages during the redraw would) are merged into one more redraw
    # with the latest value, not queued one by one.
    values = []
    control = slider("a", 0.0, 0.0, 10.0, 1.0)

    def draw(a):
        values.append(a)
        if len(values) == 2:              # the first move: five more arrive meanwhile
            for v in (2.0, 3.0, 4.0, 5.0, 6.0):
                control.value = v

    panel(draw, a=control)
    control.value = 1.0
    assert values == [0.0, 1.0, 6.0]


def test_panel_old_form_show_png_and_outputs():
    fig = Figure(figsize=(4, 2))
    ax = fig.subplots()
    line = ax.plot([0, 1], [0, 0])[0]

    def draw(a=0.0):
        line.set_ydata([0, a])
        if a > 0.5:
            print(f"a = {a}")
        show_png(fig)

    box = panel(draw, a=slider("a", 0.0, 0.0, 1.0, 0.1))
    first = image_bytes(box.image)
    assert first[:4] == b"\x89PNG" and box.out.outputs == ()
    box.children[0].children[0].value = 0.8
    assert box.image.value != first
    assert box.out.outputs[0]["text"] == "a = 0.8\n"
    box.children[0].children[0].value = 0.2
    assert box.out.outputs == ()          # the print is gone with the move


def test_panel_error_on_a_move_is_shown_and_the_figure_kept():
    def draw(a=0.0):
        if a > 0.5:
            raise ValueError(f"a = {a} is too large")
        return fig

    fig, _ = two_axes_figure(animated=True)
    box = panel(draw, a=slider("a", 0.0, 0.0, 1.0, 0.1))
    first = box.image.value
    box.children[0].children[0].value = 0.9
    (err,) = box.out.outputs
    assert err["output_type"] == "error" and "too large" in err["evalue"]
    assert box.image.value == first
    box.children[0].children[0].value = 0.1
    assert box.out.outputs == ()


def test_panel_first_draw_error_raises():
    def draw(a=0.0):
        raise ZeroDivisionError("no")

    with pytest.raises(ZeroDivisionError):
        panel(draw, a=slider("a", 0.0, 0.0, 1.0, 0.1))
    with pytest.raises(TypeError, match="value widget"):
        panel(draw, a=widgets.Button())


def test_panel_pyplot_old_form():
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def draw(a=0.0):
        plt.figure()
        plt.plot([0, 1], [0, a])
        # no show: inline backend would show it; with Agg nothing is displayed, no error
    box = panel(draw, a=slider("a", 0.0, 0.0, 1.0, 0.1))
    box.children[0].children[0].value = 0.3
    plt.close("all")
    assert box.renders == 2


@pytest.mark.parametrize("alpha", [False, True])
def test_encode_png_round_trip(alpha):
    rng = np.random.default_rng(1)
    pixels = rng.integers(0, 256, size=(7, 5, 4), dtype=np.uint8)
    png = encode_png(pixels, alpha=alpha)
    back = np.asarray(PILImage.open(io.BytesIO(png)))
    assert back.shape == (7, 5, 4 if alpha else 3)
    assert np.array_equal(back, pixels[:, :, : back.shape[2]])
    with pytest.raises(ValueError, match=r"\(height, width, 4\) uint8"):
        encode_png(pixels[:, :, :3])


def test_encode_png_deflates_with_isal_at_each_level():
    # a figure's pixels: the stream is zlib's format at every level, and level 3 is smaller
    fig = Figure(figsize=(4, 2), dpi=80)
    fig.subplots().plot(np.sin(np.linspace(0, 20, 500)))
    img = FigureImage(fig)
    img.render()
    pixels = img.rgba()
    sizes = []
    for level in (0, 1, 2, 3):
        png = encode_png(pixels, level=level)
        back = np.asarray(PILImage.open(io.BytesIO(png)))
        assert np.array_equal(back, pixels[:, :, :3]), level
        sizes.append(len(png))
    assert sizes[3] < sizes[0]
    assert vw._deflate.__name__ == "isal.isal_zlib"   # the dependency is installed
    for level in (-1, 4, 9):
        with pytest.raises(ValueError, match="level must be 0, 1, 2 or 3"):
            encode_png(pixels, level=level)


def test_transparent_figure_keeps_alpha():
    fig = Figure(figsize=(1, 1), facecolor=(1, 1, 1, 0))
    fig.subplots().plot([0, 1], [0, 1], animated=True)
    img = PILImage.open(io.BytesIO(FigureImage(fig).render()))
    assert img.mode == "RGBA"


# ------------------------------------------------------------------------ the text cache

needs_fast_text = pytest.mark.skipif(not fast_text_supported(),
                                     reason="the text cache needs matplotlib 3.11")


def text_figure():
    """Texts of every kind the panels draw: plain, mathtext with a rule, rotated, not
    antialiased, translucent, clipped, a glyph from a fallback font; all animated."""
    fig = Figure(figsize=(6, 2.5))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.set(xlim=(0, 1), ylim=(0, 1), xlabel=r"$\ddot h$ (m/s²)", title="static title")
    ax2.set(xlim=(0, 1), ylim=(0, 1))
    texts = [ax1.set_title("", animated=True, loc="right"),
             ax1.text(0.05, 0.6, "", animated=True),
             ax1.text(0.5, 0.3, "", rotation=30, color="tab:red", animated=True),
             ax2.text(0.1, 0.5, "", antialiased=False, fontsize=9, animated=True),
             ax2.text(0.2, 0.8, "", alpha=0.5, fontsize=14, animated=True),
             ax2.text(0.8, 0.1, "", clip_on=True, fontsize=20, animated=True)]
    return fig, texts


def set_texts(texts, k):
    v = 0.37 * k - 1.2
    strings = [f"pitch at 3 s: {v:+.2f}° μ", rf"$f_{{max}}$ = {v:.3g} N, $\frac{{a}}{{b}}$",
               f"tilt {v:.1f}", f"K = {v:.3f} J", f"{v:.0f} %", f"clip {v:.1f}"]
    for text, s in zip(texts, strings, strict=True):
        text.set_text(s)
    texts[1].set_y(0.6 + 0.013 * k)        # a text that moves by a fraction of a pixel


@needs_fast_text
def test_text_cache_draws_the_stock_pixels():
    cache = TextCache()
    fig_a, texts_a = text_figure()
    fig_b, texts_b = text_figure()
    fast, stock = FigureImage(fig_a, text_cache=cache), FigureImage(fig_b, text_cache=None)
    for k in (0, 1, 0, 2, 2):              # new strings, a repeat, an unchanged move
        set_texts(texts_a, k)
        set_texts(texts_b, k)
        fast.draw()
        stock.draw()
        assert np.array_equal(fast.rgba(), stock.rgba()), f"move {k}"
    assert (fast.full_draws, fast.blits) == (1, 4)
    assert cache.hits >= 6 and cache.misses >= 18   # the repeats came from the cache
    # the stock image really has the texts: without them it differs
    set_texts(texts_b, 1)
    stock.draw()
    assert not np.array_equal(fast.rgba(), stock.rgba())


@needs_fast_text
def test_cached_text_follows_changes_of_string_colour_and_position():
    cache = TextCache()
    fig, texts = text_figure()
    img = FigureImage(fig, text_cache=cache)
    ref_fig, ref_texts = text_figure()
    ref = FigureImage(ref_fig, text_cache=None)

    def same(change):
        for t in (texts, ref_texts):
            change(t)
        img.draw()
        ref.draw()
        return np.array_equal(img.rgba(), ref.rgba())
    assert same(lambda t: set_texts(t, 3))
    before = img.rgba()
    assert same(lambda t: t[0].set_text("a new string"))
    assert not np.array_equal(before, img.rgba())
    assert same(lambda t: t[0].set_color("tab:green"))     # colour: not part of the key
    assert same(lambda t: t[3].set_position((0.3, 0.4)))   # moved by whole pixels and more
    assert same(lambda t: t[4].set_fontsize(11))
    assert same(lambda t: t[2].set_rotation(-45))


@needs_fast_text
def test_text_cache_keeps_the_stock_pixels_when_full_and_in_full_draws():
    cache = TextCache(max_entries=3)       # emptied over and over
    fig, texts = text_figure()
    img = FigureImage(fig, text_cache=cache)
    ref_fig, ref_texts = text_figure()
    ref = FigureImage(ref_fig, text_cache=None)
    for k in range(4):
        set_texts(texts, k)
        set_texts(ref_texts, k)
        fig.axes[0].set_xlabel(f"x label {k}")   # a static text: stale, a full draw
        ref_fig.axes[0].set_xlabel(f"x label {k}")
        assert img.needs_full_draw()
        img.draw()
        ref.draw()
        assert np.array_equal(img.rgba(), ref.rgba()), f"move {k}"
    assert img.full_draws == 4 and img.blits == 0
    assert all(len(level) <= 3 for level in (cache._texts, cache._layouts, cache._glyphs))


@needs_fast_text
def test_text_cache_install_and_uninstall():
    fig, texts = text_figure()
    img = FigureImage(fig, text_cache=TextCache())
    img.draw()
    renderer = fig.canvas.get_renderer()
    assert "draw_text" in renderer.__dict__
    TextCache.uninstall(renderer)
    assert "draw_text" not in renderer.__dict__


def test_text_cache_falls_back_on_another_matplotlib(monkeypatch):
    monkeypatch.setattr(matplotlib, "__version__", "3.12.0")
    assert not fast_text_supported()
    monkeypatch.setattr(vw, "_FAST_TEXT", False)
    fig, texts = text_figure()
    set_texts(texts, 1)
    img = FigureImage(fig)
    assert img.text_cache is None
    img.draw()
    assert "draw_text" not in fig.canvas.get_renderer().__dict__
    fig_b, texts_b = text_figure()
    set_texts(texts_b, 1)
    FigureImage(fig_b, text_cache=None).draw()
    assert np.array_equal(img.rgba(), np.asarray(fig_b.canvas.buffer_rgba()))


def test_text_cache_rejects_bad_input():
    with pytest.raises(ValueError, match="max_entries"):
        TextCache(max_entries=0)
    with pytest.raises(TypeError, match="text_cache"):
        FigureImage(Figure(), text_cache="yes")


def test_merge_runs_keeps_overlapping_glyphs_apart():
    a = np.array([[0, 9, 9], [0, 9, 0]], dtype=np.uint8)
    b = np.array([[5, 5], [5, 0]], dtype=np.uint8)
    blank = np.zeros((2, 2), dtype=np.uint8)
    # b at (2, 1) shares one pixel with a's box, blank in a: one image
    runs = vw._merge_runs([(a, 0, 0), (b, 2, 1), (blank, 9, 9)])
    assert len(runs) == 1
    image, left, top = runs[0]
    assert (left, top) == (0, 0)
    assert image.tolist() == [[0, 9, 9, 0], [0, 9, 5, 5], [0, 0, 5, 0]]
    # b at (2, 0) covers a's inked pixel (0, 2): two images, in order
    runs = vw._merge_runs([(a, 0, 0), (b, 2, 0)])
    assert [(r[1], r[2]) for r in runs] == [(0, 0), (2, 0)]
    assert runs[0][0].tolist() == a.tolist() and runs[1][0].tolist() == b.tolist()
    assert vw._merge_runs([(blank, 0, 0)]) == []


@needs_fast_text
@pytest.mark.filterwarnings("ignore:Glyph .* missing from font")
@pytest.mark.parametrize("props", [dict(size=12), dict(size=8.5, weight="bold"),
                                   dict(size=14.4, style="italic"),
                                   dict(size=10, family="monospace")])
def test_text_metrics_equal_the_stock_metrics(props):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.font_manager import FontProperties

    fig = Figure(dpi=80)
    renderer = FigureCanvasAgg(fig).get_renderer()
    stock = renderer.get_text_width_height_descent
    cache = TextCache()
    prop = FontProperties(**props)
    ascii_ = [chr(c) for c in range(32, 127)]
    strings = ([a + b for a in ascii_ for b in "AVTWaoy.,1 "]   # kerning pairs and more
               + ["pitch (dotted: pulse ends); at 3 s: -177° x", "−μ/M = 0.123 1/s",
                  "θ₀ error 1.2e-03 deg", "ΔK = 3 J; ² ³ ≤ ≥ → ±", "ffi fl", " ", "x\ty",
                  "emoji \U0001F600 missing", "עברית", "e\u0301"])
    for s in strings:
        assert cache.text_metrics(renderer, stock, s, prop, False) == stock(s, prop, False), s
    assert vw._plain_script("tilt 1°: θ₀ −μ/M ≤ 2") and not vw._plain_script("e\u0301")


def _assert_cache_lays_out_as_matplotlib(renderer, cache, prop, s):
    """Assert that the text cache lays ``s`` out glyph for glyph as FreeType does whole (a
    fresh layout, not one cached before); return the font."""
    from matplotlib.backends.backend_agg import get_hinting_flag

    font = renderer._prepare_font(prop)
    whole = [(it.glyph_index, it.x, it.y) for it in font._layout(s, get_hinting_flag())]
    cache._shaped.clear()
    ours = [(it.glyph_index, it.x, it.y) for it in cache._shape(renderer, s, prop)[2]]
    assert ours == whole, s
    return font


@needs_fast_text
@pytest.mark.parametrize("props", [dict(size=12), dict(size=9, weight="bold"),
                                   dict(size=10, family="monospace")])
def test_word_by_word_layout_equals_the_whole_layout(props):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.font_manager import FontProperties

    renderer = FigureCanvasAgg(Figure(dpi=80)).get_renderer()
    cache = TextCache()
    prop = FontProperties(**props)
    words = ["pitch", "(dotted:", "ends);", "3 s:", "-177°", "centre", "+12.3", "mm", "K =",
             "0.123", "J", "−μ/M", "1/s", "tilt 1°:", "θ₀", "error", "AV", "To", "Wa", "y.",
             "(", ")", "f", "ffi", "'", '"', "1", "7", "L", "Y", "T"]
    rng = np.random.default_rng(3)
    strings = [" ".join(rng.choice(words, size=rng.integers(2, 7))) for _ in range(300)]
    strings += ["  double  spaces ", "T T", "A V", "Y .", "f f", "1 1"]
    composed = 0
    for s in strings:
        _assert_cache_lays_out_as_matplotlib(renderer, cache, prop, s)
        composed += any(type(it).__name__ == "_Glyph" for it in cache._shape(renderer, s, prop)[2])
    assert composed > 200                  # most strings were put together from their words


@needs_fast_text
@pytest.mark.parametrize("props", [dict(size=12), dict(size=9, weight="bold"),
                                   dict(size=14.4, style="italic"),
                                   dict(size=10, family="monospace")])
def test_numbers_laid_out_from_their_characters_equal_the_whole_layout(props):
    from matplotlib.backends.backend_agg import FigureCanvasAgg, get_hinting_flag
    from matplotlib.font_manager import FontProperties

    renderer = FigureCanvasAgg(Figure(dpi=80)).get_renderer()
    cache = TextCache()
    prop = FontProperties(**props)
    rng = np.random.default_rng(5)
    values = np.r_[rng.normal(0, 3, 60), 10.0 ** rng.uniform(-5, 5, 60), -0.0, 100.0]
    strings = [f"{v:{fmt}}" for v in values for fmt in (".3g", "+.2f", ",.1f", ".1e", ".0%")]
    strings += ["1.2\u22123", "\u22120.5", "e1", "%1"]
    strings += [f"error {s} cm, {s}" for s in strings[::7]]  # numbers among words
    numbers = 0
    for s in strings:
        font = _assert_cache_lays_out_as_matplotlib(renderer, cache, prop, s)
        numbers += cache._number(renderer, font, prop.get_size_in_points(), s, prop) is not None
    assert numbers > 400                   # most numbers were put together from characters
    # only numbers, and only of two characters or more
    font, size = renderer._prepare_font(prop), prop.get_size_in_points()
    assert cache._number(renderer, font, size, "1", prop) is None
    assert cache._number(renderer, font, size, "1a", prop) is None
    assert cache._number(renderer, font, size, "1 2", prop) is None
    assert [it.glyph_index for it in cache._number(renderer, font, size, "12", prop)] == [
        it.glyph_index for it in font._layout("12", get_hinting_flag())]


@needs_fast_text
def test_a_kerning_pair_or_a_ligature_is_not_put_together():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.font_manager import FontProperties

    renderer = FigureCanvasAgg(Figure(dpi=80)).get_renderer()
    cache = TextCache()
    prop = FontProperties(size=12)
    font, size = renderer._prepare_font(prop), 12.0
    assert cache._pair_safe(renderer, font, size, "1", "2", prop)
    assert not cache._pair_safe(renderer, font, size, "A", "V", prop)   # kerned
    assert not cache._pair_safe(renderer, font, size, "T", "o", prop)   # kerned
    assert not cache._pair_safe(renderer, font, size, "f", "i", prop)   # a ligature
    assert cache._space_safe(renderer, font, size, "", prop)
    assert cache._space_safe(renderer, font, size, "1", prop)
