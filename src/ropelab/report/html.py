"""A small Markdown -> HTML converter for the report (headings, tables, images, paragraphs,
bold, italics, code): one self-contained page, the figures inlined as data URIs."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

_CSS = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:4px 8px;text-align:right}td:first-child,th:first-child{text-align:left}"
        "img{max-width:100%;border:1px solid #eee}code{background:#f4f4f4;padding:0 3px}")


def _inline(text: str, root: Path) -> str:
    def image(m: re.Match) -> str:
        path = root / m.group(2)
        if not path.is_file():
            return html.escape(m.group(0))
        data = base64.b64encode(path.read_bytes()).decode()
        return f'<img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}">'

    out = html.escape(text, quote=False)
    out = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", image, out)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    out = re.sub(r"(?<!\w)\*(.+?)\*(?!\w)", r"<i>\1</i>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def _table(rows: list[list[str]], root: Path) -> str:
    head, rest = rows[0], [r for r in rows[1:] if not set("".join(r)) <= set("-: ")]
    return ("<table><tr>" + "".join(f"<th>{_inline(c, root)}</th>" for c in head) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{_inline(c, root)}</td>" for c in r) + "</tr>"
                      for r in rest) + "</table>")


def markdown_to_html(text: str, root: Path) -> str:
    """The report's Markdown as one self-contained HTML page (images under `root` inlined)."""
    body: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line.lstrip('#').strip(), root)}</h{level}>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            body.append(_table(rows, root))
            continue
        elif line.strip():
            body.append(f"<p>{_inline(line, root)}</p>")
        i += 1
    return ("<!doctype html><html><head><meta charset='utf-8'><title>ropelab report</title>"
            f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n")
