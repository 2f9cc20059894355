"""The report as sections of blocks (text, tables, figures), and its two renderings: REPORT.md
(tables in Markdown, figures linked as PNG) and REPORT.pdf (each section's text and tables as
monospace pages, then each of its figures on a page of its own)."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from lwail.io import write_text, write_with
from lwail.report.render import markdown, text, text_pages
from lwail.report.tables import Grid

FIGURES = "figures"
PNG_DPI = 110
WRAP = 150


@dataclass(frozen=True)
class Text:
    """Prose (Markdown-light: the same text reads in the PDF)."""

    body: str


@dataclass(frozen=True)
class Table:
    title: str
    grid: Grid


@dataclass(frozen=True)
class Plot:
    """A figure, saved as figures/<name>.png and .pdf."""

    name: str
    title: str
    figure: Figure


Block = Text | Table | Plot


@dataclass
class Section:
    title: str
    blocks: list[Block] = field(default_factory=list)

    def plots(self) -> list[Plot]:
        return [b for b in self.blocks if isinstance(b, Plot)]


def write_figures(sections: list[Section], out: Path) -> list[Path]:
    """Every figure as PNG and PDF under out/figures; the paths written."""
    written = []
    for plot in (p for s in sections for p in s.plots()):
        for fmt in ("png", "pdf"):
            path = out / FIGURES / f"{plot.name}.{fmt}"
            write_with(path, lambda tmp, f=plot.figure, fmt=fmt: _save(f, tmp, fmt))
            written.append(path)
    return written


def _save(figure: Figure, path: Path, fmt: str) -> None:
    figure.savefig(path, format=fmt, dpi=PNG_DPI if fmt == "png" else None)


def _markdown_block(block: Block) -> str:
    if isinstance(block, Text):
        return block.body
    if isinstance(block, Table):
        return f"**{block.title}**\n\n{markdown(block.grid)}"
    link = f"{FIGURES}/{block.name}"
    return f"![{block.title}]({link}.png)\n\n*{block.title}* ([PDF]({link}.pdf))"


def write_markdown(title: str, sections: list[Section], path: Path) -> None:
    parts = [f"# {title}"]
    for section in sections:
        parts.append(f"## {section.title}")
        parts += [_markdown_block(b) for b in section.blocks]
    write_text(path, "\n\n".join(parts) + "\n")


def _wrapped(body: str) -> list[str]:
    return [
        wrapped
        for line in body.splitlines()
        for wrapped in (textwrap.wrap(line, WRAP, subsequent_indent="  ") or [""])
    ]


def section_lines(section: Section) -> list[str]:
    """A section's text and tables as fixed-width lines (figures named, drawn on later pages)."""
    lines = [section.title, "=" * len(section.title), ""]
    for block in section.blocks:
        if isinstance(block, Text):
            lines += [*_wrapped(block.body), ""]
        elif isinstance(block, Table):
            lines += [block.title, "", *text(block.grid), ""]
        else:
            lines += [f"[figure on a following page: {block.title}]", ""]
    return lines


def write_pdf(title: str, sections: list[Section], path: Path) -> None:
    def render(tmp: Path) -> None:
        with PdfPages(tmp, metadata={"Title": title}) as pdf:
            for section in sections:
                for page in text_pages(section_lines(section)):
                    pdf.savefig(page)
                for plot in section.plots():
                    pdf.savefig(plot.figure)

    write_with(path, render)
