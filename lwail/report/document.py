"""The report as a document of blocks (text, tables, figures): a title page, then sections. It
is written twice: REPORT.md (Markdown tables, figures linked as PNG) and REPORT.pdf
(`lwail.report.typeset`, from the same blocks and the figures' PDF files).

Text is Markdown-light so that both renderings read it: paragraphs, "- " bullet lines,
`inline code`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

from lwail.io import write_text, write_with
from lwail.report.tables import Grid

FIGURES = "figures"
PNG_DPI = 130


@dataclass(frozen=True)
class Text:
    body: str


@dataclass(frozen=True)
class Table:
    caption: str
    grid: Grid


@dataclass(frozen=True)
class Plot:
    """A figure, saved as figures/<name>.png and .pdf, with its caption."""

    name: str
    caption: str
    figure: Figure


Block = Text | Table | Plot


@dataclass
class Section:
    title: str
    blocks: list[Block] = field(default_factory=list)


@dataclass(frozen=True)
class Document:
    title: str
    front: list[Block]
    """The title page: the summary and the verdicts."""
    sections: list[Section]

    def plots(self) -> list[Plot]:
        blocks = [*self.front, *(b for s in self.sections for b in s.blocks)]
        return [b for b in blocks if isinstance(b, Plot)]


def write_figures(document: Document, out: Path) -> list[Path]:
    """Every figure as PNG and PDF under out/figures; the paths written."""
    written = []
    for plot in document.plots():
        for fmt in ("png", "pdf"):
            path = out / FIGURES / f"{plot.name}.{fmt}"
            write_with(path, lambda tmp, f=plot.figure, fmt=fmt: _save(f, tmp, fmt))
            written.append(path)
    return written


def _save(figure: Figure, path: Path, fmt: str) -> None:
    if fmt == "png":
        figure.savefig(path, format=fmt, dpi=PNG_DPI)
    else:  # no creation date: the same runs give the same file, whatever the day
        figure.savefig(path, format=fmt, metadata={"CreationDate": None})


def markdown_table(grid: Grid) -> str:
    """A Markdown table; a cell's lines are joined by <br>."""

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    body = [line(["<br>".join(x for x in cell if x) for cell in row]) for row in grid.rows]
    return "\n".join([line(grid.header), line(["---"] * len(grid.header)), *body])


def _markdown_block(block: Block) -> str:
    if isinstance(block, Text):
        return block.body
    if isinstance(block, Table):
        return f"**{block.caption}**\n\n{markdown_table(block.grid)}"
    link = f"{FIGURES}/{block.name}"
    return f"![{block.name}]({link}.png)\n\n*{block.caption}* ([PDF]({link}.pdf))"


def anchor(title: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")


def write_markdown(document: Document, path: Path) -> None:
    parts = [f"# {document.title}", *(_markdown_block(b) for b in document.front), "## Contents"]
    parts.append("\n".join(f"- [{s.title}](#{anchor(s.title)})" for s in document.sections))
    for section in document.sections:
        parts.append(f"## {section.title}")
        parts += [_markdown_block(b) for b in section.blocks]
    write_text(path, "\n\n".join(parts) + "\n")
