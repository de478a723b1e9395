"""The chapters' outputs in the static book, made to read offline (a Sphinx extension).

Two kinds of output would need the network in a static page:

1. Slider panels (ipywidgets), which need widget code from a CDN, and a kernel to move.
2. HTML outputs that link a stylesheet on another host: matplotlib's animation player
   (``HTMLWriter``/``to_jshtml``, used by ``vtolbook.animation``) links Font Awesome 4 from a
   CDN for its buttons. The links are dropped: the theme's own Font Awesome (served from the
   build) draws those icons.

Slider panels in detail: the figure and its settings as plain HTML, no widget code.

A chapter's slider panel is an ipywidgets tree (sliders above an output or an image). The
book has no Python behind its pages, so a live widget would be a row of sliders that move and
redraw nothing. ipywidgets' embed manager, which draws widgets in static pages, would also
have to be loaded from a CDN. Instead, this Sphinx extension replaces every widget output of a
chapter by what the chapter drew when it ran, from the widget state the run saved:

- sliders and other value controls become one line each, ``label: value`` with their range;
- output areas become their outputs (the figure as an image, text, HTML), image widgets an
  image;
- boxes keep their children in order;

and adds a note that moving the sliders needs ``make lab`` (or ``make demo CH=NN``). Where it
can, the book precomputes: a hidden last cell appended to each chapter it executes
(:data:`FRAMES_CELL`, :func:`save_panel_frames`) steps each slider of each panel over its
range, the others at their starting values, and records the figures; the panel's sliders
are then working range inputs that swap those figures (``_static/vtolbook-panels.js``), with
no kernel. The page holds no widget code and no widget state (myst-nb's ``<script>`` of it
is dropped, and ``nb_ipywidgets_js`` is empty in ``conf.py``), so it reads offline.
"""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path

from docutils import nodes

__all__ = ["render_widget", "static_panel", "drop_remote_stylesheets", "save_panel_frames",
           "setup"]

WIDGET_VIEW = '<script type="application/vnd.jupyter.widget-view+json">'
STATE_KEY = "ipywidgets_state"
_IPY_MODEL = "IPY_MODEL_"
_BOXES = {"VBoxModel": "vbox", "HBoxModel": "hbox", "BoxModel": "vbox", "GridBoxModel": "hbox",
          "AccordionModel": "vbox", "TabModel": "vbox", "StackModel": "vbox"}
_IMAGE_MIMES = ("image/png", "image/jpeg", "image/gif")
_REMOTE_CSS = re.compile(r'<link[^>]*rel="stylesheet"[^>]*href="(?:https?:)?//[^"]*"[^>]*>\s*')


def drop_remote_stylesheets(html_text: str) -> str:
    """Return ``html_text`` without ``<link rel="stylesheet">`` tags to other hosts."""
    return _REMOTE_CSS.sub("", html_text)


#: Frames precomputed per slider (the other sliders at their starting values).
FRAMES_PER_SLIDER = 11


def _grid(slider, count: int) -> list:
    """Up to ``count`` values of ``slider`` on its steps from min to max, with its own value."""
    low, high, step = slider.min, slider.max, slider.step or (slider.max - slider.min) / 10
    n_steps = max(1, round((high - low) / step))
    picks = sorted({round(i * n_steps / (count - 1)) for i in range(count)})
    values = [type(slider.value)(low + k * step) if isinstance(slider.value, int)
              else round(low + k * step, 12) for k in picks]
    return sorted(set(values) | {slider.value})


def _descendants(widget):
    yield widget
    for child in getattr(widget, "children", ()):
        yield from _descendants(child)


def save_panel_frames(path: str, frames_per_slider: int = FRAMES_PER_SLIDER) -> None:
    """Run in a chapter's kernel after its last cell: record each panel's figure per slider value.

    For every live ipywidgets box that holds sliders and an image (a slider panel), each slider
    in turn takes up to ``frames_per_slider`` values over its range, the others keeping their
    starting values; the panel redraws on each change (synchronously, in this kernel), and the
    image it shows is recorded (re-encoded as a compressed PNG). The slider goes back to its
    starting value after. Written to ``path`` as JSON: panel model id -> slider model id ->
    ``{"values": [...], "images": [base64 PNG, ...]}``. A panel that cannot be stepped (a redraw
    raises) is left out: the book shows it as a static panel.
    """
    import io

    import ipywidgets as widgets
    from ipywidgets.widgets.widget import _instances
    from PIL import Image as PILImage

    from vtolbook.widgets import image_bytes

    live = list(_instances.values())
    inside = {id(c) for w in live for c in getattr(w, "children", ())}
    found = {}
    for root in live:
        if id(root) in inside or not isinstance(root, widgets.Box):
            continue
        parts = list(_descendants(root))
        sliders = [w for w in parts if isinstance(w, widgets.FloatSlider | widgets.IntSlider)]
        images = [w for w in parts if isinstance(w, widgets.Image)]
        if not sliders or not images:
            continue

        def shot(image=images[0]):
            buf = io.BytesIO()
            PILImage.open(io.BytesIO(image_bytes(image))).save(buf, format="PNG", optimize=True)
            return base64.b64encode(buf.getvalue()).decode("ascii")

        panel = {}
        try:
            for slider in sliders:
                start = slider.value
                values = _grid(slider, frames_per_slider)
                shots = []
                for value in values:
                    slider.value = value
                    shots.append(shot())
                slider.value = start
                panel[slider.model_id] = {"values": values, "images": shots}
        except Exception:  # noqa: BLE001 - any failure: this panel stays static
            continue
        found[root.model_id] = panel
    with open(path, "w", encoding="utf-8") as out:
        json.dump(found, out)


def _ref(value) -> str | None:
    if isinstance(value, str) and value.startswith(_IPY_MODEL):
        return value[len(_IPY_MODEL):]
    return None


def _number(value, fmt: str | None) -> str:
    """Format a control's value as its readout does (d3-format specs are Python's, mostly)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return html.escape(str(value))
    spec = fmt or ".3g"
    if spec.endswith("g") and "~" not in spec and "#" not in spec:
        spec = "#" + spec          # d3's "g" keeps trailing zeros (0.210), as the readout shows
    try:
        return format(value, spec.replace("~", ""))
    except (TypeError, ValueError):
        return format(value, ".3g")


def _pre(text: str) -> str:
    return f'<pre class="vtolbook-static-text">{html.escape(text)}</pre>'


def _img(mime: str, base64_data: str) -> str:
    src = f"data:{mime};base64,{base64_data}"
    return f'<img class="vtolbook-static-figure" src="{src}" alt="figure">'


def _url_img(url: str) -> str:
    """Return an image widget's URL as an <img> if it is an image's base64 ``data:`` URL.

    Any other URL would be a request to load from elsewhere, which the offline book does
    not make: such an image becomes a note that it needs a kernel.
    """
    match = re.fullmatch(r"data:(image/[a-z+]+);base64,([A-Za-z0-9+/=]+)", url)
    if match is None:
        return "<p>(This figure needs a kernel.)</p>"
    return _img(match[1], match[2])


def _div(inner_html: str) -> str:
    return f'<div class="vtolbook-static-html">{inner_html}</div>'


def _output_html(output: dict) -> str:
    kind = output.get("output_type")
    if kind == "stream":
        return _pre("".join(output.get("text", "")))
    if kind == "error":
        return _pre(f'{output.get("ename", "")}: {output.get("evalue", "")}')
    data = output.get("data", {})
    for mime in _IMAGE_MIMES:
        if mime in data:
            return _img(mime, "".join(data[mime]).replace("\n", ""))
    if "image/svg+xml" in data:
        return "".join(data["image/svg+xml"])
    if "text/html" in data:
        return "".join(data["text/html"])
    if "text/plain" in data:
        return _pre("".join(data["text/plain"]))
    return ""


def _precomputed_html(model: dict, frames: dict) -> str:
    """Return a working range input over the precomputed values of one slider."""
    state = model["state"]
    fmt = state.get("readout_format")
    shown = [_number(v, fmt) for v in frames["values"]]
    start = min(range(len(frames["values"])),
                key=lambda i: abs(frames["values"][i] - state.get("value", 0)))
    label = html.escape(state.get("description", "") or "")
    data = html.escape(json.dumps({"shown": shown, "images": frames["images"], "start": start}),
                       quote=True)
    return (f'<div class="vtolbook-static-control vtolbook-precomputed" data-frames="{data}">'
            f'<label><span class="vtolbook-static-label">{label}</span> '
            f'<input type="range" min="0" max="{len(shown) - 1}" step="1" value="{start}"> '
            f'<output class="vtolbook-static-value">{shown[start]}</output></label></div>')


def _control_html(model: dict) -> str:
    state = model["state"]
    label = html.escape(state.get("description", "") or "")
    name = model["model_name"]
    if "_options_labels" in state:                     # Dropdown, ToggleButtons, SelectionSlider
        labels = state["_options_labels"]
        index = state.get("index")
        if isinstance(index, list | tuple):
            value = ", ".join(html.escape(str(labels[i])) for i in index)
        else:
            value = html.escape(str(labels[index])) if index is not None else "none"
        extent = ""
    elif name.endswith("RangeSliderModel"):
        low, high = state.get("value", [None, None])
        fmt = state.get("readout_format")
        value = f"{_number(low, fmt)} to {_number(high, fmt)}"
        extent = f"from {_number(state.get('min'), fmt)} to {_number(state.get('max'), fmt)}"
    elif "value" in state:
        fmt = state.get("readout_format")
        value = _number(state["value"], fmt)
        extent = (f"from {_number(state['min'], fmt)} to {_number(state['max'], fmt)}"
                  if "min" in state and "max" in state else "")
    else:                                              # a Button: nothing to show
        return ""
    extent = f' <span class="vtolbook-static-range">(slider {extent})</span>' if extent else ""
    return (f'<div class="vtolbook-static-control"><span class="vtolbook-static-label">{label}'
            f'</span> <span class="vtolbook-static-value">{value}</span>{extent}</div>')


def render_widget(model_id: str, state: dict, frames: dict | None = None,
                  _seen: frozenset = frozenset()) -> str:
    """Return static HTML for the widget ``model_id`` of a saved widget ``state``.

    Parameters
    ----------
    model_id : str
        The id of a widget model (a widget-view output's ``model_id``).
    state : dict
        The ``state`` mapping of a notebook's ``application/vnd.jupyter.widget-state+json``
        metadata: model id -> ``{"model_name", "state", "buffers"}``.
    frames : dict, optional
        Precomputed figures of this panel (:func:`save_panel_frames`): slider model id ->
        ``{"values", "images"}``; those sliders become working range inputs.
    """
    frames = frames or {}
    model = state.get(model_id)
    if model is None or model_id in _seen:
        return ""
    seen = _seen | {model_id}
    name, values = model.get("model_name", ""), model.get("state", {})
    if name in _BOXES:
        children = "".join(render_widget(_ref(c) or "", state, frames, seen)
                           for c in values.get("children", []))
        return f'<div class="vtolbook-static-{_BOXES[name]}">{children}</div>'
    if name == "OutputModel":
        return "".join(_output_html(o) for o in values.get("outputs", []))
    if name == "ImageModel":
        buffers = {tuple(b["path"]): b["data"] for b in model.get("buffers", [])
                   if b.get("encoding") == "base64"}
        data = buffers.get(("value",))
        if not data:
            return ""
        fmt = re.sub(r"[^a-z+]", "", str(values.get("format", "png")).lower()) or "png"
        if fmt == "url":  # the value is the URL itself (a panel sends a data: URL)
            return _url_img(base64.b64decode(data).decode("ascii", "replace"))
        mime = "image/svg+xml" if fmt == "svg+xml" else f"image/{fmt}"
        return _img(mime, data)
    if name in ("HTMLModel", "HTMLMathModel"):
        return _div(str(values.get("value", "")))
    if name == "LabelModel":
        return _div(html.escape(str(values.get("value", ""))))
    if name.endswith("StyleModel") or name == "LayoutModel":
        return ""
    if model_id in frames:
        return _precomputed_html(model, frames[model_id])
    return _control_html(model)


def static_panel(model_id: str, state: dict, frames: dict | None = None) -> str:
    """Return the whole static panel: the widget as HTML, framed, and what it needs to move."""
    body = render_widget(model_id, state, frames) or "<p>(This output needs a kernel.)</p>"
    if "vtolbook-precomputed" in body:
        note = ("Static page: these sliders show figures computed when the book was built, "
                "each slider on its own with the others at their starting values. For any "
                "combination, run the chapter in JupyterLab (<code>make lab</code>) or as a "
                "dashboard (<code>make demo CH=NN</code>).")
    elif "vtolbook-static-control" in body:
        note = ("Static page: the figure was drawn with the settings listed above when the book "
                "was built. To move the sliders, run the chapter in JupyterLab "
                "(<code>make lab</code>) or as a dashboard (<code>make demo CH=NN</code>).")
    else:
        note = ("Static page: an interactive output, shown as it was when the book was built "
                "(<code>make lab</code> runs it live).")
    return (f'<div class="vtolbook-static-panel">{body}'
            f'<p class="vtolbook-static-note">{note}</p></div>')


def _page_state(app, docname: str) -> dict:
    js_files = getattr(app.env, "nb_metadata", {}).get(docname, {}).get("js_files", {})
    entry = js_files.get(STATE_KEY)
    if not entry:
        return {}
    return json.loads(entry[1].get("body", "{}")).get("state", {})


def offline_outputs(app, doctree, docname: str) -> None:
    """Make the outputs of ``docname`` offline: static panels, no remote stylesheets."""
    state = _page_state(app, docname)
    frames = _page_frames(app, docname)
    number = docname.rsplit("/", 1)[-1][:2]
    for raw in list(doctree.findall(nodes.raw)):
        if raw.get("format") != "html":
            continue
        text = raw.astext().strip()
        if not text.startswith(WIDGET_VIEW):
            kept = drop_remote_stylesheets(raw.astext())
            if kept != raw.astext():
                raw.parent.replace(raw, nodes.raw("", kept, format="html"))
            continue
        view = json.loads(text[len(WIDGET_VIEW):].rsplit("</script>", 1)[0])
        model_id = view.get("model_id", "")
        panel = static_panel(model_id, state, frames.get(model_id))
        if number.isdigit():
            panel = panel.replace("CH=NN", f"CH={number}")
        raw.parent.replace(raw, nodes.raw("", panel, format="html"))
    # The page needs no widget state or widget code any more. (In memory only: Sphinx saved
    # its environment before writing, so an incremental build finds the state again.)
    getattr(app.env, "nb_metadata", {}).get(docname, {}).get("js_files", {}).pop(STATE_KEY, None)


def _frames_file(app, docname: str) -> Path:
    return Path(app.outdir).parent / "book-frames" / f"{docname}.json"


def _page_frames(app, docname: str) -> dict:
    path = _frames_file(app, docname)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


#: Appended to each chapter the book executes (never to the chapter file): a hidden last cell
#: that records the panels' figures (:func:`save_panel_frames`) for the static sliders.
FRAMES_CELL = """

```{{code-cell}} ipython3
:tags: [remove-cell]

import sys as _sys
_sys.path.insert(0, {ext!r})
from offline_outputs import save_panel_frames as _save_panel_frames
_save_panel_frames({path!r})
del _sys, _save_panel_frames
```
"""


def add_frames_cell(app, docname: str, source: list[str]) -> None:
    """Append :data:`FRAMES_CELL` to a chapter's text before myst-nb executes it."""
    if docname.startswith("notebooks/") and "```{code-cell}" in source[0]:
        app.env.note_dependency(__file__)  # a change here re-executes the chapters
        path = _frames_file(app, docname)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.unlink(missing_ok=True)
        source[0] = source[0].rstrip("\n") + "\n" + FRAMES_CELL.format(
            ext=str(Path(__file__).resolve().parent), path=str(path))


def setup(app):
    """Register the rewriting (runs when each page's doctree is resolved, before writing)."""
    app.connect("source-read", add_frames_cell)
    app.connect("doctree-resolved", offline_outputs)
    app.add_js_file("vtolbook-panels.js", defer="defer")
    return {"parallel_read_safe": True, "parallel_write_safe": True}
