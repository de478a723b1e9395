"""The demo's conversion of chapters for Voilà (demo/), and the book's static slider panels."""

from __future__ import annotations

import base64
import re
import sys
from pathlib import Path

import jupytext
import nbformat
import pytest
from markdown_it import MarkdownIt
from mdit_py_plugins.amsmath import amsmath_plugin
from mdit_py_plugins.colon_fence import colon_fence_plugin
from mdit_py_plugins.dollarmath import dollarmath_plugin
from mdit_py_plugins.myst_blocks import myst_block_plugin

from demo.chapters import NOTEBOOKS, chapter_title, chapters, find_chapter
from demo.myst import myst_to_html_markdown
from demo.notebook import demo_notebook
from demo.serve import listing, server_env, voila_command

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "book" / "_ext"))
from offline_outputs import drop_remote_stylesheets, render_widget, static_panel  # noqa: E402

REPORT = """Before.

:::{admonition} In the report (§8f)
:class: in-the-report

**Report:** the report says $k_r = 1.65$.

**Right:** $k_r = k_1$.
:::
After."""


def render(markdown: str) -> str:
    """CommonMark to HTML, as nbconvert does for Voilà (HTML blocks pass through)."""
    return MarkdownIt("commonmark").render(markdown)


def test_admonition_becomes_a_box_with_markdown_inside():
    out = myst_to_html_markdown(REPORT)
    assert ":::" not in out and "{admonition}" not in out and ":class:" not in out
    html = render(out)
    assert '<div class="admonition in-the-report">' in html
    assert '<p class="admonition-title">In the report (§8f)</p>' in html
    # the body stays Markdown: bold rendered, maths left for MathJax
    assert "<strong>Report:</strong> the report says $k_r = 1.65$." in html
    assert html.index("<p>Before.</p>") < html.index("admonition") < html.index("<p>After.</p>")


@pytest.mark.parametrize("name, title", [("note", "Note"), ("warning", "Warning"),
                                         ("seealso", "See also"), ("tip", "Tip")])
def test_named_admonitions_get_their_default_title(name, title):
    html = render(myst_to_html_markdown(f":::{{{name}}}\nBody *text*.\n:::\n"))
    assert f'<div class="admonition {name}">' in html
    assert f'<p class="admonition-title">{title}</p>' in html
    assert "<em>text</em>" in html


def test_dropdown_becomes_details_and_open_is_kept():
    closed = render(myst_to_html_markdown(":::{dropdown} Solution\n$J = J_c$\n:::"))
    assert '<details class="dropdown">' in closed and "<summary>Solution</summary>" in closed
    assert "$J = J_c$" in closed and "</details>" in closed
    opened = myst_to_html_markdown("```{dropdown} Hint\n:open:\ntext\n```")
    assert "<details" in opened and " open>" in opened and ":open:" not in opened


def test_nested_directives():
    src = "::::{note}\nOuter\n:::{dropdown} Inner\ninner body\n:::\n::::"
    html = render(myst_to_html_markdown(src))
    assert html.index('<div class="admonition note">') < html.index("<details")
    assert html.index("</details>") < html.rindex("</div>")
    assert "<p>inner body</p>" in html and "::::" not in html


def test_roles_comments_and_targets():
    out = myst_to_html_markdown(
        "(sec-label)=\n% a comment\nSee {ref}`the hover check <sec-hover>`, {eq}`eq-1`, "
        "{math}`x^2` and H{sub}`2`O; code `{ref}` stays.")
    assert "(sec-label)=" not in out and "a comment" not in out
    assert "See the hover check, eq-1, $x^2$ and H<sub>2</sub>O" in out
    assert "`{ref}`" in out


def test_code_fences_and_maths_are_untouched():
    src = ("```python\n:::{note}\nnot a directive\n:::\n```\n\n"
           "$$\n\\begin{aligned} a &= b \\end{aligned}\n$$")
    assert myst_to_html_markdown(src) == src


def test_front_matter_opening_a_cell_is_dropped():
    out = myst_to_html_markdown("---\nnumbering: false\n---\n\n# 5. Transfer functions\n")
    assert out.strip() == "# 5. Transfer functions"
    rule = "Text\n\n---\n\nmore"          # a thematic break later in a cell stays
    assert myst_to_html_markdown(rule) == rule


def test_math_directive_becomes_display_maths():
    out = myst_to_html_markdown("```{math}\n:label: eq-j\nJ = J_c + 2 m d^2\n```")
    assert out.strip() == "$$\nJ = J_c + 2 m d^2\n$$"


def test_find_chapter_by_number_and_errors():
    first = chapters()[0]
    number = first.name[:2]
    assert find_chapter(number) == first
    assert find_chapter(str(int(number))) == first
    assert find_chapter(first.stem) == first
    with pytest.raises(ValueError, match="chapters: " + first.stem):
        find_chapter("99")
    with pytest.raises(ValueError, match="not a chapter number"):
        find_chapter("eight")
    with pytest.raises(ValueError, match="no chapter"):
        find_chapter(number + "-no-such-name")


def test_listing_names_every_chapter():
    text = listing()
    for path in chapters():
        assert f"CH={path.name[:2]}" in text
        assert chapter_title(path).split(". ", 1)[-1] in text


def test_demo_notebook(tmp_path):
    chapter = next(p for p in chapters() if ":::{admonition}" in p.read_text())
    source = jupytext.read(chapter)
    target = demo_notebook(chapter, tmp_path)
    assert target == tmp_path / f"{chapter.stem}.ipynb"
    nb = nbformat.read(target, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3" and "jupytext" not in nb.metadata
    # first cell: the kernel works in notebooks/, as in JupyterLab and the tests
    assert repr(str(NOTEBOOKS)) in nb.cells[0].source
    code = [c.source for c in source.cells if c.cell_type == "code"]
    assert [c.source for c in nb.cells[1:] if c.cell_type == "code"] == code
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert ":::{" not in markdown and 'class="admonition' in markdown
    assert "numbering: false" not in markdown
    removed = [c for c in source.cells if c.cell_type == "markdown"
               and "remove-cell" in c.metadata.get("tags", [])]
    assert len([c for c in nb.cells if c.cell_type == "markdown"]) == \
        len([c for c in source.cells if c.cell_type == "markdown"]) - len(removed)


@pytest.mark.parametrize("chapter", chapters(), ids=lambda p: p.name[:2])
def test_every_chapter_converts_without_raw_myst(chapter, tmp_path):
    """`make demo CH=NN` for every chapter: no directive or role is left for Voila to print raw."""
    nb = nbformat.read(demo_notebook(chapter, tmp_path), as_version=4)
    markdown = [c.source for c in nb.cells if c.cell_type == "markdown"]
    raw = [line for text in markdown for line in text.splitlines()
           if re.match(r"\s*(:{3,}|`{3,})\{", line) or re.search(r"\{[a-z-]+\}`", line)]
    assert not raw, f"{chapter.name}: MyST left raw in the demo: {raw[:3]}"


def test_server_is_local_with_token_and_isolated(tmp_path):
    cmd = voila_command(Path("x.ipynb"), 8899, "tok")
    assert "--Voila.ip=127.0.0.1" in cmd and "--token=tok" in cmd and "--port=8899" in cmd
    assert not any("disable" in a.lower() or "xsrf" in a.lower() for a in cmd)
    env = server_env({"HOME": "/home/x", "VTOLBOOK_TESTING": "1", "JUPYTER_TOKEN": "",
                      "VTOLBOOK_PARAMS": "controlbook"}, home=tmp_path)
    assert "VTOLBOOK_TESTING" not in env and "JUPYTER_TOKEN" not in env
    assert env["VTOLBOOK_PARAMS"] == "controlbook"
    for var in ("JUPYTER_CONFIG_DIR", "IPYTHONDIR", "MPLCONFIGDIR", "JUPYTER_DATA_DIR"):
        assert Path(env[var]).is_relative_to(tmp_path)
    assert (Path(env["JUPYTER_PATH"]) / "voila" / "templates" / "vtolbook" / "conf.json").exists()


PNG = base64.b64encode(b"\x89PNG fake").decode()


def widget_state() -> dict:
    def model(name, **state):
        return {"model_name": name, "model_module": "@jupyter-widgets/controls", "state": state}

    return {
        "s1": model("FloatSliderModel", description="drag μ (kg/s)", value=0.21, min=0.0,
                    max=1.0, readout_format=".3g", style="IPY_MODEL_st"),
        "s2": model("IntSliderModel", description="n", value=3, min=1, max=9,
                    readout_format="d"),
        "st": model("SliderStyleModel", description_width="190px"),
        "box": model("VBoxModel", children=["IPY_MODEL_s1", "IPY_MODEL_s2"]),
        "out": model("OutputModel", outputs=[{"output_type": "display_data", "metadata": {},
                                              "data": {"image/png": PNG, "text/plain": "fig"}}]),
        "img": {"model_name": "ImageModel", "state": {"format": "png"},
                "buffers": [{"path": ["value"], "encoding": "base64", "data": PNG}]},
        "panel": model("VBoxModel", children=["IPY_MODEL_box", "IPY_MODEL_out", "IPY_MODEL_img"]),
    }


def test_static_panel_shows_settings_and_figures():
    html = static_panel("panel", widget_state())
    assert "drag μ (kg/s)" in html and ">0.210<" in html and "from 0.00 to 1.00" in html
    assert ">3<" in html and "from 1 to 9" in html
    assert html.count(f"data:image/png;base64,{PNG}") == 2   # the output and the image widget
    assert "make lab" in html and "make demo CH=NN" in html
    assert "<script" not in html


def test_an_image_that_shows_a_data_url_is_that_image():
    # Panels send their figure as a data: URL (Image format "url"): its bytes are the URL.
    def url_image(url):
        return {"u": {"model_name": "ImageModel", "state": {"format": "url"},
                      "buffers": [{"path": ["value"], "encoding": "base64",
                                   "data": base64.b64encode(url.encode()).decode()}]}}

    html = render_widget("u", url_image(f"data:image/png;base64,{PNG}"))
    assert f'src="data:image/png;base64,{PNG}"' in html
    for elsewhere in ("https://example.org/fig.png", "data:text/html;base64,PHA+"):
        html = render_widget("u", url_image(elsewhere))
        assert "<img" not in html and "needs a kernel" in html


def test_a_real_panel_reads_in_the_static_book():
    # The panel's own widget state as a notebook saves it, rendered as the book renders it:
    # what the book shows must follow however vtolbook.widgets sends its figure.
    import ipywidgets as widgets
    import matplotlib.pyplot as plt
    from ipywidgets.embed import dependency_state

    from vtolbook.widgets import image_bytes, panel

    def draw(height):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, height])
        return fig

    shown = panel(draw, height=widgets.FloatSlider(value=1.0, min=0.0, max=2.0))
    html = static_panel(shown.model_id, dependency_state(shown))
    sources = re.findall(r'<img class="vtolbook-static-figure" src="([^"]+)"', html)
    png = base64.b64encode(image_bytes(shown.image)).decode("ascii")
    assert sources == [f"data:image/png;base64,{png}"]
    plt.close("all")


def test_static_panel_of_a_missing_model_says_so():
    assert "needs a kernel" in static_panel("nope", widget_state())
    assert render_widget("st", widget_state()) == ""


def test_remote_stylesheets_are_dropped_local_ones_kept():
    page = ('<link rel="stylesheet" href="https://maxcdn.example/fa.min.css">\n'
            '<link rel="stylesheet" href="_static/local.css"><div class="animation"></div>')
    assert drop_remote_stylesheets(page) == '<link rel="stylesheet" href="_static/local.css">' \
        '<div class="animation"></div>'


def test_precomputed_sliders_swap_the_figures():
    frames = {"s1": {"values": [0.0, 0.21, 0.5, 1.0], "images": ["A", "B", "C", "D"]}}
    html = static_panel("panel", widget_state(), frames)
    assert html.count('type="range"') == 1                  # s1 works, s2 stays a readout
    assert 'max="3"' in html and 'value="1"' in html         # starts at its own value, 0.21
    assert "&quot;images&quot;: [&quot;A&quot;, &quot;B&quot;" in html
    assert "from 1 to 9" in html                             # s2, not precomputed
    assert "each slider on its own" in html and "make lab" in html


def test_precompute_grid_covers_the_range_and_the_start():
    from offline_outputs import _grid

    class Slider:
        min, max, step, value = 0.02, 0.5, 0.01, 0.21

    values = _grid(Slider, 11)
    assert values[0] == 0.02 and values[-1] == 0.5 and 0.21 in values
    assert len(values) <= 12 and values == sorted(values)

    class IntSlider:
        min, max, step, value = 1, 4, 1, 2

    assert _grid(IntSlider, 11) == [1, 2, 3, 4]


@pytest.mark.parametrize("chapter", chapters(), ids=lambda p: p.name[:2])
def test_the_book_reads_every_code_cell(chapter):
    """The book's MyST parser (dollarmath, amsmath) must see every cell jupytext sees.

    A line of a Markdown cell that starts with ``\\begin{...}`` (say, inside $...$ wrapped over
    two lines) opens an amsmath block that runs on to a later ``\\end{...}``, swallowing the
    code cells between: the book then fails with a NameError (or shows raw text).
    """
    text = chapter.read_text(encoding="utf-8")
    parser = (MarkdownIt("commonmark").use(myst_block_plugin).use(colon_fence_plugin)
              .use(dollarmath_plugin).use(amsmath_plugin))
    body = text.split("\n---\n", 1)[1]                       # after the jupytext header
    seen = [t for t in parser.parse(body)
            if t.type == "fence" and t.info.strip().startswith("{code-cell}")]
    cells = [c for c in jupytext.read(chapter).cells if c.cell_type == "code"]
    assert len(seen) == len(cells), (
        f"{chapter.name}: the book's parser sees {len(seen)} of {len(cells)} code cells; "
        "a Markdown line starting with \\begin{...} opens an amsmath block (rewrap it)")


def test_save_panel_frames_records_a_panels_figures(tmp_path):
    """The static book's frames come from a real panel (whose image is a data: URL)."""
    import io
    import json

    import numpy as np
    from matplotlib.figure import Figure
    from offline_outputs import save_panel_frames
    from PIL import Image as PILImage

    from vtolbook.widgets import panel, slider

    fig = Figure(figsize=(3, 2))
    line, = fig.subplots().plot([0, 1], [0, 0], animated=True)

    def draw(a=0.0):
        line.set_ydata([0, a])
        return fig

    box = panel(draw, a=slider("a", 0.0, -1.0, 1.0, 0.5))
    save_panel_frames(str(tmp_path / "frames.json"), frames_per_slider=3)
    frames = json.loads((tmp_path / "frames.json").read_text())
    control = box.children[0].children[0]
    recorded = frames[box.model_id][control.model_id]
    assert recorded["values"] == [-1.0, 0.0, 1.0]
    pictures = [PILImage.open(io.BytesIO(base64.b64decode(b))) for b in recorded["images"]]
    assert all(p.size == (240, 160) for p in pictures)
    pixels = [np.asarray(p.convert("RGB")) for p in pictures]
    assert not np.array_equal(pixels[0], pixels[2])     # the line moved
    assert control.value == 0.0                          # put back
