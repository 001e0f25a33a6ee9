"""A report as a list of blocks, rendered to Markdown and to self-contained HTML."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MatplotlibFigure

__all__ = [
    "Block",
    "Figure",
    "Heading",
    "Paragraph",
    "Report",
    "Table",
    "to_html",
    "to_markdown",
]


@dataclass(frozen=True, slots=True)
class Heading:
    """A section title."""

    text: str
    level: int = 2


@dataclass(frozen=True, slots=True)
class Paragraph:
    """Text; ``**bold**``, ``*italic*`` and ```code``` spans are kept in both renderings."""

    text: str


@dataclass(frozen=True, slots=True)
class Table:
    """A table with units in its header; ``name`` is its CSV file in ``data/``."""

    name: str
    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True, slots=True)
class Figure:
    """A figure written as ``figures/<stem>.png`` and ``.svg``."""

    stem: str
    caption: str


Block = Heading | Paragraph | Table | Figure


@dataclass(slots=True)
class Report:
    """What the report holds before it is written.

    Attributes
    ----------
    blocks : list of Block
    figures : dict of str to callable
        Builders of the matplotlib figures, by stem (drawn when written).
    series : dict of str to (header, columns)
        Time series for ``data/<name>.csv`` and the ``.mat`` file.
    """

    blocks: list[Block] = field(default_factory=list)
    figures: dict[str, Callable[[], MatplotlibFigure]] = field(default_factory=dict)
    series: dict[str, tuple[list[str], list[np.ndarray]]] = field(default_factory=dict)

    def add(self, *blocks: Block) -> None:
        """Append blocks."""
        self.blocks.extend(blocks)

    def figure(self, stem: str, caption: str, builder: Callable[[], MatplotlibFigure]) -> None:
        """Append a figure and remember how to draw it."""
        self.figures[stem] = builder
        self.blocks.append(Figure(stem=stem, caption=caption))

    @property
    def tables(self) -> list[Table]:
        """The tables, in order."""
        return [block for block in self.blocks if isinstance(block, Table)]


def _markdown_table(table: Table) -> str:
    lines = [
        f"*Table: {table.caption}* ([data/{table.name}.csv](data/{table.name}.csv))",
        "",
        "| " + " | ".join(table.header) + " |",
        "|" + "|".join([":---"] + ["---:"] * (len(table.header) - 1)) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in table.rows]
    return "\n".join(lines)


def to_markdown(title: str, blocks: Sequence[Block]) -> str:
    """The report as Markdown, figures linked from ``figures/``."""
    parts = [f"# {title}"]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"{'#' * block.level} {block.text}")
        elif isinstance(block, Paragraph):
            parts.append(block.text)
        elif isinstance(block, Table):
            parts.append(_markdown_table(block))
        else:
            parts.append(
                f"![{block.caption}](figures/{block.stem}.png)\n\n*Figure: {block.caption}* "
                f"([SVG](figures/{block.stem}.svg))"
            )
    return "\n\n".join(parts) + "\n"


def _inline(text: str) -> str:
    escaped = html.escape(text)
    escaped = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", escaped)
    escaped = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", escaped)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", escaped)


_STYLE = """
body { font-family: system-ui, -apple-system, Segoe UI, Roboto, sans-serif; max-width: 62rem;
       margin: 2rem auto; padding: 0 1rem; color: #1d2430; line-height: 1.5; }
h1 { font-size: 1.7rem; border-bottom: 2px solid #2a6db0; padding-bottom: .3rem; }
h2 { font-size: 1.3rem; margin-top: 2.2rem; color: #1f4f82; }
table { border-collapse: collapse; margin: .6rem 0 1.2rem; font-size: .88rem; }
th, td { border: 1px solid #c9d2dc; padding: .25rem .55rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
th { background: #eef3f8; }
caption { caption-side: top; text-align: left; font-style: italic; padding-bottom: .3rem; }
figure { margin: 1rem 0 1.6rem; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e8ee; }
figcaption { font-size: .88rem; font-style: italic; }
code { background: #f2f4f7; padding: 0 .2rem; }
"""


def to_html(title: str, blocks: Sequence[Block], images: dict[str, bytes]) -> str:
    """The report as one HTML file with every figure embedded (no network needed).

    Parameters
    ----------
    title : str
    blocks : sequence of Block
    images : dict of str to bytes
        PNG bytes of each figure, by stem.
    """
    body = [f"<h1>{html.escape(title)}</h1>"]
    for block in blocks:
        if isinstance(block, Heading):
            body.append(f"<h{block.level}>{_inline(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            body.append(f"<p>{_inline(block.text)}</p>")
        elif isinstance(block, Table):
            head = "".join(f"<th>{_inline(cell)}</th>" for cell in block.header)
            rows = "".join(
                "<tr>" + "".join(f"<td>{_inline(cell)}</td>" for cell in row) + "</tr>"
                for row in block.rows
            )
            body.append(
                f'<table id="{block.name}"><caption>{_inline(block.caption)} '
                f'(<a href="data/{block.name}.csv">CSV</a>)</caption>'
                f"<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"
            )
        else:
            data = base64.b64encode(images[block.stem]).decode("ascii")
            body.append(
                f'<figure id="{block.stem}"><img alt="{html.escape(block.caption)}" '
                f'src="data:image/png;base64,{data}"><figcaption>{_inline(block.caption)} '
                f'(<a href="figures/{block.stem}.svg">SVG</a>)</figcaption></figure>'
            )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head>"
        f"<body>{''.join(body)}</body></html>\n"
    )
