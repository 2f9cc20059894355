"""REPORT.pdf: the document typeset with Typst, through the `typst` package from PyPI.

Why Typst: the package bundles the compiler and its fonts in one wheel (no LaTeX, no system
libraries such as WeasyPrint's Pango), compiles in well under a second, and gives what a report
needs from a short generated source: a title page, a table of contents, real tables that break
across pages, figures embedded as vector PDF with captions, page numbers, and text a PDF reader
can search and extract. Only the fonts bundled with the compiler are used
(`ignore_system_fonts`), and the document carries no date, so that a machine's fonts or the day
never change the output.

Every piece of report text enters the source as a Typst string literal (`_string`), so no
character of a run name or a caption is read as markup.
"""

from __future__ import annotations

import re
from pathlib import Path

from lwail.io import write_with
from lwail.report.document import FIGURES, Block, Document, Plot, Table, Text
from lwail.report.figures import WIDTH
from lwail.report.tables import Grid

PREAMBLE = """\
#set document(title: {title}, date: none)
#set page(paper: "a4", margin: (x: 1.7cm, y: 1.9cm), numbering: "1 / 1", number-align: center)
#set text(size: 9.5pt)
#set par(justify: false)
#set heading(numbering: "1.")
#set figure(numbering: none)
#show figure.where(kind: table): set figure.caption(position: top)
#show figure.where(kind: table): set block(breakable: true)
#show figure.caption: set text(size: 8.5pt)
#show table: set text(size: 7.5pt)
#set table(stroke: 0.4pt + luma(170), inset: 3pt)
#show raw: set text(size: 8.5pt)
"""
INLINE = re.compile(r"(`[^`]+`|\*\*[^*]+\*\*)")


def _string(text: str) -> str:
    """`text` as a Typst string literal."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def inline(text: str) -> str:
    """Markdown-light inline text (`code`, **bold**) as Typst markup of string literals."""
    parts = []
    for piece in INLINE.split(text):
        if piece.startswith("`") and piece.endswith("`") and len(piece) > 1:
            parts.append(f"#raw({_string(piece[1:-1])})")
        elif piece.startswith("**") and piece.endswith("**") and len(piece) > 3:
            parts.append(f"#strong({_string(piece[2:-2])})")
        elif piece:
            parts.append(f"#{_string(piece)}")
    return "".join(parts)


def _paragraphs(body: str) -> list[str]:
    """Paragraphs (blank-line separated; lines joined) and runs of '- ' lines as lists."""
    out: list[str] = []
    items: list[str] = []
    lines: list[str] = []

    def flush() -> None:
        if lines:
            out.append(inline(" ".join(lines)))
            lines.clear()
        if items:
            out.append("#list(" + ", ".join(f"[{inline(i)}]" for i in items) + ")")
            items.clear()

    for line in body.splitlines():
        if line.startswith("- "):
            if lines:
                flush()
            items.append(line[2:])
        elif not line.strip():
            flush()
        else:
            if items:
                flush()
            lines.append(line.strip())
    flush()
    return out


def _cell(lines: list[str]) -> str:
    return "[" + "#linebreak()".join(inline(x) for x in lines if x) + "]"


def table(grid: Grid) -> str:
    header = ", ".join(f"[#strong({_string(h)})]" for h in grid.header)
    cells = ",\n    ".join(_cell(cell) for row in grid.rows for cell in row)
    return (
        f"table(\n    columns: {len(grid.header)},\n    align: left,\n"
        f"    table.header({header}),\n    {cells}\n  )"
    )


def _block(block: Block) -> str:
    if isinstance(block, Text):
        return "\n\n".join(_paragraphs(block.body))
    if isinstance(block, Table):
        return f"#figure(\n  {table(block.grid)},\n  caption: [{inline(block.caption)}],\n)"
    return _plot(block)


def _plot(plot: Plot) -> str:
    width = min(100, round(100 * plot.figure.get_size_inches()[0] / WIDTH))
    path = _string(f"{FIGURES}/{plot.name}.pdf")
    return f"#figure(image({path}, width: {width}%), caption: [{inline(plot.caption)}])"


def source(document: Document) -> str:
    """The Typst source: page 1 (title and abstract), then the contents with the sections
    following on the same page."""
    parts = [PREAMBLE.format(title=_string(document.title))]
    title = _string(document.title)
    parts.append(f'#align(center, text(size: 18pt, weight: "bold", {title}))')
    front = "\n\n".join(_block(b) for b in document.front)
    parts.append(f"#[\n#set text(size: 8pt)\n{front}\n]")  # page 1 holds the abstract
    parts.append("#pagebreak()\n#outline(depth: 1)")  # the sections follow on its page
    for section in document.sections:
        parts.append(f"#heading(level: 1, {_string(section.title)})")
        parts += [_block(b) for b in section.blocks]
    return "\n\n".join(parts) + "\n"


def write_pdf(document: Document, out: Path) -> Path:
    """out/REPORT.pdf, its figures read from out/figures (`write_figures` first)."""
    import typst

    pdf = typst.compile(source(document).encode(), root=str(out), ignore_system_fonts=True)
    path = out / "REPORT.pdf"
    write_with(path, lambda tmp: tmp.write_bytes(pdf))
    return path
