"""Grids as text: Markdown tables for REPORT.md, monospace blocks and pages for REPORT.pdf."""

from __future__ import annotations

from matplotlib.figure import Figure

from lwail.report.tables import Grid

PAGE_SIZE = (11.69, 8.27)
"""A4 landscape, inches."""
MARGIN = 0.4
"""Inches on every side of a text page."""
MAX_FONT, MIN_FONT = 8.0, 4.0
LINE_SPACING = 1.25
CHAR_WIDTH = 0.6
"""Width of a monospace character, in units of the font size (DejaVu Sans Mono)."""


def markdown(grid: Grid) -> str:
    """A Markdown table; a cell's lines are joined by <br>."""

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    body = [line(["<br>".join(x for x in cell if x) for cell in row]) for row in grid.rows]
    return "\n".join([line(grid.header), line(["---"] * len(grid.header)), *body])


def text(grid: Grid) -> list[str]:
    """Fixed-width lines: columns padded to their widest line, rows of multi-line cells
    separated by a rule when any cell has more than one line."""
    columns = [[[h]] + [row[i] for row in grid.rows] for i, h in enumerate(grid.header)]
    widths = [max(len(x) for cell in column for x in cell) for column in columns]
    tall = any(len(cell) > 1 for row in grid.rows for cell in row)

    def block(cells: list[list[str]]) -> list[str]:
        height = max(len(c) for c in cells)
        padded = [c + [""] * (height - len(c)) for c in cells]
        return [
            "  ".join(p[i].ljust(w) for p, w in zip(padded, widths, strict=True)).rstrip()
            for i in range(height)
        ]

    rule = "-" * (sum(widths) + 2 * (len(widths) - 1))
    lines = [*block([[h] for h in grid.header]), rule]
    for row in grid.rows:
        lines += block(row) + ([rule] if tall else [])
    return lines


def text_pages(lines: list[str]) -> list[Figure]:
    """Monospace pages holding `lines`: the font shrinks (to MIN_FONT) to fit the widest line,
    and the lines flow onto as many pages as they need."""
    width_pt = (PAGE_SIZE[0] - 2 * MARGIN) * 72
    height_pt = (PAGE_SIZE[1] - 2 * MARGIN) * 72
    widest = max([len(x) for x in lines] + [1])
    size = max(MIN_FONT, min(MAX_FONT, width_pt / (CHAR_WIDTH * widest)))
    per_page = max(1, int(height_pt / (size * LINE_SPACING)))
    pages = []
    for start in range(0, max(len(lines), 1), per_page):
        page = Figure(figsize=PAGE_SIZE)
        page.text(
            MARGIN / PAGE_SIZE[0],
            1 - MARGIN / PAGE_SIZE[1],
            "\n".join(lines[start : start + per_page]),
            family="monospace",
            fontsize=size,
            va="top",
            linespacing=LINE_SPACING,
        )
        pages.append(page)
    return pages
