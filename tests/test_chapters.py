"""The chapters' shape (CONTRIBUTING.md), read from the MyST text without running them.

Running them is nbval's job (tests/conftest.py); these checks catch a chapter that
runs but has lost what makes it a chapter: its goals, a slider, exercises with
self-checks, the report callouts, and the cells that pin its results.
"""

from __future__ import annotations

import re
from pathlib import Path

import jupytext
import pytest

from vtolbook import errata

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
CHAPTERS = sorted(NOTEBOOKS.glob("[0-9][0-9]-*.md"))

#: Chapters that do not fly the VTOL: the one line that chooses their vehicle instead of
#: ``VTOLParams.from_env()``. The quadcopter chapter flies the multi-rotor report's vehicle,
#: which ``VTOLBOOK_PARAMS`` does not select (it still runs in both passes of ``make test``).
OTHER_VEHICLE = {"15-quadcopter": "quad.QuadParams.report()"}

#: The appendices: numbered like the chapters (the suite, the book and ``make demo`` pick
#: them up) with the same title cell, conventions and pins, but no lesson of their own: no
#: learning goals, exercises, slider or vehicle line.
APPENDICES = {"20-errata", "21-notation"}


def is_appendix(path) -> bool:
    return path.stem in APPENDICES


def test_the_six_chapters_of_part_one_exist():
    numbers = [int(p.name[:2]) for p in CHAPTERS]
    assert numbers[:6] == [1, 2, 3, 4, 5, 6]


@pytest.fixture(params=CHAPTERS, ids=lambda p: p.stem)
def chapter(request):
    nb = jupytext.read(request.param)
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    return request.param, nb, markdown, code


def test_is_a_myst_notebook_with_a_numbered_title(chapter):
    path, nb, markdown, _ = chapter
    assert nb.metadata["jupytext"]["text_representation"]["format_name"] == "myst"
    number = int(path.name[:2])
    assert re.search(rf"^# {number}\. \S", markdown, re.MULTILINE), "title '# N. Title'"


def test_has_learning_goals_exercises_and_pins(chapter):
    path, _, markdown, code = chapter
    assert re.search(r"^## What this chapter pins", markdown, re.MULTILINE)
    if is_appendix(path):
        return
    assert re.search(r"learning goals", markdown, re.IGNORECASE)
    assert re.search(r"^## Exercises", markdown, re.MULTILINE)
    assert re.search(r"^## What this chapter pins", markdown, re.MULTILINE)
    assert "Exercise(" in code and ".check(" in code
    assert ":::{dropdown}" in markdown, "exercise solutions in a dropdown"


def test_pins_are_assertions_after_the_heading(chapter):
    _, nb, _, _ = chapter
    heading = next(i for i, c in enumerate(nb.cells)
                   if c.cell_type == "markdown" and "## What this chapter pins" in c.source)
    pins = [c.source for c in nb.cells[heading:] if c.cell_type == "code"]
    assert sum(s.count("assert ") for s in pins) >= 5


#: Chapters beyond the reports (Part IV: the course goes on where the VTOL report stops):
#: they correct the report where it touches them, but need not.
BEYOND_THE_REPORTS = {"16-frequency-response", "17-loop-gain-margins", "18-loopshaping",
                      "19-lqr"}


def test_has_a_slider_panel_and_report_callout(chapter):
    path, _, markdown, code = chapter
    if is_appendix(path):
        pytest.skip("an appendix has no slider and corrects nothing itself")
    assert "panel(" in code and "slider(" in code
    if path.stem not in BEYOND_THE_REPORTS:
        assert re.search(r":::\{admonition\} In the (multi-rotor )?report", markdown)


def test_vehicle_chosen_in_one_line(chapter):
    path, _, _, code = chapter
    if is_appendix(path):
        pytest.skip("an appendix flies no vehicle")
    if path.stem in OTHER_VEHICLE:
        assert OTHER_VEHICLE[path.stem] in code and "from_env" not in code
        return
    assert "VTOLParams.from_env()" in code


def test_admonitions_are_closed(chapter):
    _, nb, _, _ = chapter
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        opened = len(re.findall(r"^:::\{", cell.source, re.MULTILINE))
        closed = len(re.findall(r"^:::\s*$", cell.source, re.MULTILINE))
        assert opened == closed, cell.source[:80]


def test_every_code_cell_is_closed(chapter):
    """Each ```{code-cell} has its closing fence before the next cell and the end of the file.

    jupytext reads an unclosed last cell to the end of the file; the book does not (its
    extension appends a cell to the text, which then lands inside the open one).
    """
    path, _, _, _ = chapter
    opened_at = None
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line.startswith("```{code-cell}"):
            assert opened_at is None, f"{path.name}: line {number} opens a cell inside the one " \
                                      f"of line {opened_at}"
            opened_at = number
        elif opened_at is not None and line.rstrip() == "```":
            opened_at = None
    assert opened_at is None, f"{path.name}: the code cell of line {opened_at} is never closed"


# ------------------------------------------------------------------ the conventions
# CONTRIBUTING.md, "Conventions every chapter follows": the form of the "In the report"
# callouts, of the pinned assertions and of the first cell. They are checked for every
# chapter, present and future, so that an errata appendix can be generated from the
# callouts and a newcomer's JupyterLab looks the same in every chapter.

# The callouts are read and checked by vtolbook.errata, which also makes the errata appendix
# (chapter 20) from them: one reader of the form, here and in the book.
CALLOUT_LABELS = errata.CALLOUT_LABELS
report_callouts = errata.callouts
callout_problems = errata.callout_problems


def test_every_report_callout_has_the_three_parts(chapter):
    path, _, markdown, _ = chapter
    found = list(report_callouts(markdown))
    bad = {title: callout_problems(title, options, body) for title, options, body in found}
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"{path.name}: callouts not in the CONTRIBUTING.md form: {bad}"


def test_callout_check_catches_each_missing_part():
    good = ("In the report (§4a)", [":class: in-the-report"],
            "**Report:** it says 1.\n\n**Right:** it is 2.\n\n**Why:** a sign.")
    assert callout_problems(*good) == []
    title, options, body = good
    assert callout_problems("In the report", options, body)               # no section
    assert callout_problems(title, [":class: warning"], body)              # wrong class
    for label in CALLOUT_LABELS:                                            # a part missing
        assert callout_problems(title, options, body.replace(label, "Also"))
    swapped = "**Right:** 2.\n\n**Report:** 1.\n\n**Why:** a sign."
    assert callout_problems(title, options, swapped)                       # wrong order
    inline = "**Report:** 1. **Right:** 2.\n\n**Why:** a sign."
    assert callout_problems(title, options, inline)                        # not its own paragraph
    assert callout_problems("In the multi-rotor report (§4, eq. (16))", options, body) == []


def pins_section(nb):
    """The cells of the 'What this chapter pins' section: its heading cell and what follows."""
    start = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown"
                 and c.source.lstrip().startswith("## What this chapter pins"))
    end = next((i for i in range(start + 1, len(nb.cells)) if nb.cells[i].cell_type == "markdown"
                and re.match(r"#{1,2} ", nb.cells[i].source.lstrip())), len(nb.cells))
    return nb.cells[start], nb.cells[start + 1:end]


def test_pins_are_collapsed_and_kept_out_of_the_book(chapter):
    path, nb, _, _ = chapter
    heading, cells = pins_section(nb)
    assert heading.metadata.get("jp-MarkdownHeadingCollapsed") is True, \
        f"{path.name}: the pins heading cell needs +++ {{\"jp-MarkdownHeadingCollapsed\": true}}"
    parts = [p for p in re.split(r"\n\s*\n", heading.source.strip()) if p.strip()]
    assert len(parts) == 2 and len(parts[0].splitlines()) == 1, \
        f"{path.name}: the pins heading cell is the heading and one sentence, got {parts}"
    assert cells and all(c.cell_type == "code" for c in cells), \
        f"{path.name}: only code cells under the pins heading (say what they pin in comments)"
    untagged = [c.source[:60] for c in cells if "remove-cell" not in c.metadata.get("tags", [])]
    assert not untagged, f"{path.name}: pinned cells without the tag remove-cell: {untagged}"


def test_first_cell_is_the_title_with_the_numbering_front_matter(chapter):
    path, nb, _, _ = chapter
    first = nb.cells[0]
    assert first.cell_type == "markdown" and not first.metadata.get("tags"), \
        f"{path.name}: the first cell is the visible title cell (no tags)"
    match = re.match(r"---\n(?P<yaml>.*?)\n---\n+# \d+\. \S", first.source, re.DOTALL)
    assert match, f"{path.name}: the first cell opens with the front matter, then '# N. Title'"
    assert "numbering: false" in match["yaml"].splitlines()


#: Chapters whose text the book's parser (myst-nb with the extensions of book/conf.py) reads
#: into fewer code cells than jupytext does, with the reason. Each is a bug in the chapter:
#: remove its entry when the chapter is fixed (the test then passes, and xfail is strict).
BOOK_PARSE_KNOWN: dict[str, str] = {}
# (Chapter 15 was one until its fix: a markdown line starting with \begin{pmatrix}, inside
# inline math, opened an amsmath block that swallowed the next three code cells.)


def test_the_book_reads_the_same_cells_as_jupyterlab(chapter, request):
    """myst-nb (make book) must see every code cell that jupytext (JupyterLab, nbval) sees.

    Runs where the ``book`` extra is installed (after a first ``make book``), skipped elsewhere.
    """
    read = pytest.importorskip("myst_nb.core.read").read_myst_markdown_notebook
    MdParserConfig = pytest.importorskip("myst_parser.config.main").MdParserConfig

    path, nb, _, _ = chapter
    if path.stem in BOOK_PARSE_KNOWN:
        request.applymarker(pytest.mark.xfail(reason=BOOK_PARSE_KNOWN[path.stem], strict=True))
    config = MdParserConfig(enable_extensions={"colon_fence", "dollarmath", "amsmath"})
    book = read(path.read_text(encoding="utf-8"), config=config)
    count = lambda cells: sum(c.cell_type == "code" for c in cells)  # noqa: E731
    assert count(book.cells) == count(nb.cells), \
        f"{path.name}: the book reads {count(book.cells)} code cells, jupytext {count(nb.cells)}"


def test_no_html_player_links_another_host(chapter):
    """matplotlib's ``to_jshtml()`` links a stylesheet from a CDN: chapters go through
    ``vtolbook.animation.jshtml`` (or ``animate``), which leave it out."""
    _, nb, _, _ = chapter
    for cell in nb.cells:
        if cell.cell_type == "code":
            calls = re.findall(r"\.to_jshtml\(|\.to_html5_video\(", cell.source)
            assert calls == [], cell.source[:120]
