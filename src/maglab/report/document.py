"""A report as data (sections of text, tables and figures) rendered to self-contained HTML and to Markdown."""

import base64
import html
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Table:
    """A table: a caption, column headers and rows of already-formatted cells."""

    caption: str
    headers: tuple
    rows: tuple


@dataclass(frozen=True)
class Figure:
    """A PNG figure with its caption; ``name`` is the file stem used when figures are also written to disk."""

    name: str
    caption: str
    png: bytes


@dataclass(frozen=True)
class Section:
    """A titled section: paragraphs, then tables, then figures."""

    title: str
    paragraphs: tuple = ()
    tables: tuple = ()
    figures: tuple = field(default_factory=tuple)


_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 70em; margin: 2em auto; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
caption { caption-side: top; font-weight: bold; text-align: left; padding-bottom: 0.3em; }
figure { margin: 1em 0; } figcaption { font-style: italic; }
img { max-width: 100%; }
"""


def render_html(title, sections):
    """Self-contained HTML (figures embedded as base64 PNG, no external resources)."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    for section in sections:
        parts.append(f"<section><h2>{html.escape(section.title)}</h2>")
        parts.extend(f"<p>{html.escape(p)}</p>" for p in section.paragraphs)
        for table in section.tables:
            parts.append(f"<table><caption>{html.escape(table.caption)}</caption><tr>")
            parts.extend(f"<th>{html.escape(str(h))}</th>" for h in table.headers)
            parts.append("</tr>")
            for row in table.rows:
                parts.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>")
            parts.append("</table>")
        for figure in section.figures:
            data = base64.b64encode(figure.png).decode("ascii")
            parts.append(f'<figure><img alt="{html.escape(figure.caption)}" src="data:image/png;base64,{data}">'
                         f"<figcaption>{html.escape(figure.caption)}</figcaption></figure>")
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def render_markdown(title, sections):
    """A Markdown summary: the same text and tables; figures named by caption only."""
    lines = [f"# {title}", ""]
    for section in sections:
        lines += [f"## {section.title}", ""]
        for paragraph in section.paragraphs:
            lines += [paragraph, ""]
        for table in section.tables:
            lines += [f"**{table.caption}**", "", "| " + " | ".join(map(str, table.headers)) + " |",
                      "|" + "---|" * len(table.headers)]
            lines += ["| " + " | ".join(map(str, row)) + " |" for row in table.rows]
            lines.append("")
        for figure in section.figures:
            lines += [f"*Figure: {figure.caption}* (in report.html)", ""]
    return "\n".join(lines)
