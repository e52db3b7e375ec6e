"""A self-contained ``report.html`` beside ``report.md``: tables, figures and videos embedded.

The Markdown report is the source: headings, paragraphs, lists and pipe tables are
turned into HTML, ``![alt](file.png)`` images and links to ``.mp4`` files become
``<img>`` and ``<video>`` elements whose data are embedded as ``data:`` URIs, so the
one file can be mailed or archived and opened anywhere without its directory.
"""

from __future__ import annotations

import base64
import html
import os
import re
from pathlib import Path

from ringrail._atomic import atomic_write_text

__all__ = ["markdown_to_html", "write_html_report"]

_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_LINK = re.compile(r"\[([^\]]*)\]\(([^)\s]+)\)")
_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")
_BULLET = re.compile(r"^\s*[-*]\s+")
_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".svg": "image/svg+xml", ".mp4": "video/mp4"}

_STYLE = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;
color:#222}table{border-collapse:collapse;margin:1em 0;font-size:14px}
th,td{border:1px solid #bbb;padding:4px 8px}
th{background:#eee}td{text-align:right}td:first-child{text-align:left}img,video{max-width:100%}
code{background:#f3f3f3;padding:0 3px}"""


def _data_uri(path: Path) -> str | None:
    mime = _MIME.get(path.suffix.lower())
    if mime is None or not path.is_file():
        return None
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"


def _inline(text: str, base: Path) -> str:
    """Escape ``text`` and render images, videos, links, code and bold."""
    out, pos = [], 0
    for m in re.finditer(rf"{_IMAGE.pattern}|{_LINK.pattern}", text):
        out.append(_plain(text[pos : m.start()]))
        is_image = m.group(0).startswith("!")
        alt, target = (m.group(1), m.group(2)) if is_image else (m.group(3), m.group(4))
        uri = _data_uri(base / target) if "://" not in target else None
        if target.lower().endswith(".mp4") and uri:
            out.append(
                f'<video controls muted loop preload="auto" src="{uri}" '
                f'title="{html.escape(target)}">'
                f"</video>"
            )
        elif is_image and uri:
            out.append(f'<img alt="{html.escape(alt)}" src="{uri}">')
        else:
            out.append(f'<a href="{html.escape(target)}">{_plain(alt)}</a>')
        pos = m.end()
    out.append(_plain(text[pos:]))
    return "".join(out)


def _plain(text: str) -> str:
    t = html.escape(text, quote=False)
    t = _CODE.sub(r"<code>\1</code>", t)
    return _BOLD.sub(r"<strong>\1</strong>", t)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def markdown_to_html(
    markdown: str, base: str | os.PathLike = ".", title: str = "ringrail report"
) -> str:
    """The HTML page of a Markdown report; files it refers to are read from ``base``."""
    base = Path(base)
    lines = markdown.splitlines()
    body: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if (
            line.startswith("|")
            and i + 1 < len(lines)
            and re.match(r"^\|[\s:|-]+\|\s*$", lines[i + 1])
        ):
            head = "".join(f"<th>{_inline(c, base)}</th>" for c in _cells(line))
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(
                    "<tr>"
                    + "".join(f"<td>{_inline(c, base)}</td>" for c in _cells(lines[i]))
                    + "</tr>"
                )
                i += 1
            body.append(
                f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
            )
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", line)
        if m:
            n = len(m.group(1))
            body.append(f"<h{n}>{_inline(m.group(2), base)}</h{n}>")
        elif _BULLET.match(line):
            items = []
            while i < len(lines) and _BULLET.match(lines[i]):
                items.append(f"<li>{_inline(_BULLET.sub('', lines[i]), base)}</li>")
                i += 1
            body.append(f"<ul>{''.join(items)}</ul>")
            continue
        elif line.strip():
            para = [line]
            while (
                i + 1 < len(lines)
                and lines[i + 1].strip()
                and not re.match(r"^(#|\||\s*[-*]\s)", lines[i + 1])
            ):
                i += 1
                para.append(lines[i])
            body.append(f"<p>{_inline(' '.join(para), base)}</p>")
        i += 1
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta '
        f'charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def write_html_report(path: str | os.PathLike, markdown_path: str | os.PathLike) -> Path:
    """Write the self-contained HTML form of ``markdown_path`` to ``path`` (atomically)."""
    md = Path(markdown_path)
    return atomic_write_text(path, markdown_to_html(md.read_text(encoding="utf-8"), md.parent))
