"""The report's summary page as one self-contained HTML file, readable offline.

The Markdown page (`sim.reporting.report`) is rendered by Python-Markdown (tables extension) and
every figure it references is embedded as a base64 data URI, so the file can be mailed
or opened anywhere without the PNGs beside it.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from cloverleaf.kernel.extras import missing_extra

STYLE = ("body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}"
         "th{background:#eee}img{max-width:100%}")


def _embed(page: str, base: Path) -> str:
    def data_uri(m: re.Match[str]) -> str:
        src = base / m.group(1)
        if not src.is_file():
            return m.group(0)
        return f'src="data:image/png;base64,{base64.b64encode(src.read_bytes()).decode()}"'

    return re.sub(r'src="([^":]+\.png)"', data_uri, page)


def write_html(markdown_page: Path, title: str) -> Path:
    try:
        import markdown  # deferred: only reports need it
    except ImportError as exc:
        raise missing_extra("markdown", "the report's HTML page") from exc

    body = markdown.markdown(markdown_page.read_text(), extensions=["tables"])
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n{_embed(body, markdown_page.parent)}\n</body></html>\n")
    out = markdown_page.with_suffix(".html")
    out.write_text(page)
    return out
