"""Slider panels for the chapters: a few sliders driving a figure that redraws at once.

The pattern every chapter uses::

    def draw(amplitude_deg=10.0):
        ...                      # compute, then plot with matplotlib
    panel(draw, amplitude_deg=slider("amplitude", 10, 1, 60, 1, "deg"))

:func:`panel` wraps :func:`ipywidgets.interactive_output`, so the figure is drawn
once when the panel is created (which is what runs in CI) and again on each slider
move. Keep ``draw`` fast (well under 0.1 s): a slider that lags does not teach.
The fastest pattern builds the figure once, and ``draw`` only changes the artists'
data and calls :func:`show_png` (one PNG at a fixed size, without the tight-bounding-box
pass that ``display(fig)`` does): about 70 ms per redraw for two axes.
"""

from __future__ import annotations

import io
from collections.abc import Callable

import ipywidgets as widgets
from IPython.display import Image, display

__all__ = ["slider", "int_slider", "panel", "show_png"]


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


def panel(draw: Callable[..., object], **controls: widgets.ValueWidget) -> widgets.VBox:
    """Return sliders above a figure that ``draw(**values)`` redraws on every change.

    Parameters
    ----------
    draw : callable
        Called with one keyword argument per control; it draws with matplotlib
        (the figure is shown and closed by the inline backend).
    **controls : ipywidgets widgets
        The sliders (or other value widgets), by the keyword ``draw`` expects.
    """
    if not controls:
        raise ValueError("panel() needs at least one control")
    out = widgets.interactive_output(draw, controls)
    return widgets.VBox([widgets.VBox(list(controls.values())), out])


def show_png(fig, dpi: float = 80) -> None:
    """Display a matplotlib figure as one PNG at its own size.

    Cheaper than ``display(fig)`` (no tight bounding box, no second rendering), which
    is what a slider panel redrawing a persistent figure wants.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (a ``matplotlib.figure.Figure`` made without pyplot is not shown
        a second time by the inline backend).
    dpi : float, optional
        Resolution of the PNG.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    display(Image(buf.getvalue()))
