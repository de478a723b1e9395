import ipywidgets as widgets
import numpy as np
import pytest
import sympy as sp

from vtolbook.exercises import Exercise, check
from vtolbook.widgets import panel, slider


def test_numeric_check_with_tolerance_and_hint():
    ex = Exercise("1.1", expected=12.753, unit="N", hint="half the weight")
    assert ex.check(12.75)
    wrong = ex.check(10.0)
    assert not wrong and "half the weight" in str(wrong) and "too small" in str(wrong)
    assert "sign" in str(ex.check(-12.753))
    unanswered = ex.check(None)
    assert not unanswered and not unanswered.answered
    garbage = ex.check("abc")
    assert not garbage and "expected a number" in str(garbage)


def test_array_shape_is_checked():
    assert check([1.0, 2.0], np.array([1.0, 2.0]))
    res = check([1.0, 2.0, 3.0], np.array([1.0, 2.0]))
    assert not res and "shape" in str(res)
    assert not check([np.nan, 2.0], [1.0, 2.0])


def test_sympy_check():
    x = sp.Symbol("x")
    assert check(1, sp.sin(x) ** 2 + sp.cos(x) ** 2)
    assert not check(x, sp.Integer(1))
    M = sp.Matrix([[x, 0], [0, 1]])
    assert check(sp.Matrix([[x, 0], [0, 1]]), M)
    assert not check(sp.Matrix([x]), M)


def test_result_renders_html():
    assert "correct" in check(1.0, 1.0)._repr_html_()


def test_slider_validation_and_panel_draws_once():
    with pytest.raises(ValueError, match="outside"):
        slider("gain", 5.0, 0.0, 1.0, 0.1)
    with pytest.raises(ValueError, match="step"):
        slider("gain", 0.5, 0.0, 1.0, 0.0)
    calls = []
    box = panel(lambda a: calls.append(a), a=slider("a", 0.5, 0.0, 1.0, 0.1, "m"))
    assert isinstance(box, widgets.VBox)
    assert calls == [0.5]
    box.children[0].children[0].value = 0.7
    assert calls[-1] == pytest.approx(0.7)
    with pytest.raises(ValueError):
        panel(lambda: None)
