"""HTML building blocks of the report: number formatting, tables, figures, sections, page."""

from __future__ import annotations

import base64
import html
import io
import re
from collections.abc import Callable, Sequence

import pandas as pd

from ..io import dumps_json

__all__ = ["fmt", "esc", "table", "frame_rows", "figure", "figure_of", "section", "caption",
           "page", "CSS", "IMAGES_SCRIPT", "page_height_estimate"]

esc = html.escape


def fmt(v, digits: int = 4) -> str:
    """A cell value for a reader: yes/no, a dash for NaN/None, no "-0"."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if hasattr(v, "item") and not isinstance(v, str):
        v = v.item()
    if isinstance(v, float):
        if v != v:  # NaN: not applicable, or a failed solve
            return "\u2014"
        s = f"{v:.{digits}g}"
        return "0" if re.fullmatch(r"-0(\.0*)?(e[+-]?\d+)?", s) else s
    if isinstance(v, int):
        return str(v)
    return "\u2014" if v is None else str(v)


def _cell_class(v) -> str:
    """Text cells are left-aligned (numbers right-aligned by the CSS)."""
    return ' class="s"' if isinstance(v, str) and not re.fullmatch(r"[-+0-9.eE \u00b1]+", v) \
        else ""


def table(rows: Sequence[dict], cls: str = "", digits: int = 4) -> str:
    """An HTML table of ``rows`` (dicts with the same keys; the keys are the headers)."""
    if not rows:
        return "<p>(empty)</p>"
    cols = list(rows[0])
    head = "".join(f"<th>{esc(str(c))}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td{_cell_class(r.get(c))}>{esc(fmt(r.get(c), digits))}</td>"
                         for c in cols) + "</tr>"
        for r in rows
    )
    klass = f' class="{cls}"' if cls else ""
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def frame_rows(df: pd.DataFrame, columns: dict[str, str] | None = None) -> list[dict]:
    """Rows of ``df``; ``columns`` maps column -> header (and selects, in that order)."""
    if columns is not None:
        df = df[[c for c in columns if c in df.columns]].rename(columns=columns)
    return [{k: (None if pd.isna(v) else v) for k, v in r.items()}
            for r in df.to_dict(orient="records")]


def figure(png: bytes, alt: str, text: str, half: bool = False) -> str:
    """A ``<figure>`` with the PNG bytes embedded and a one-sentence caption."""
    data = base64.b64encode(png).decode()
    if not data:
        raise ValueError(f"empty figure {alt!r}")
    klass = ' class="half"' if half else ""
    return (f'<figure{klass}><img alt="{esc(alt)}" src="data:image/png;base64,{data}"/>'
            f"<figcaption>{esc(text)}</figcaption></figure>")


def figure_of(plot: Callable, *args, alt: str, text: str, half: bool = False) -> str:
    """Render ``plot(*args, buffer)`` (a study's plot function) into an embedded figure."""
    buf = io.BytesIO()
    plot(*args, buf)
    return figure(buf.getvalue(), alt, text, half)


def caption(text: str) -> str:
    """The one plain sentence under a table."""
    return f'<p class="caption">{esc(text)}</p>'


def section(sid: str, title: str, body: str, note: str = "") -> str:
    note_html = f'<p class="note">{esc(note)}</p>' if note else ""
    return f'<section id="{sid}"><h2>{esc(title)}</h2>{note_html}{body}</section>'


CSS = """body{font-family:sans-serif;max-width:1120px;margin:1.5em auto;padding:0 1em;color:#222}
h2{border-bottom:2px solid #ccd;padding-bottom:2px;margin-top:1.6em}h3{margin-bottom:0.3em}
table{border-collapse:collapse;margin:0.6em 0;font-size:13px}
td,th{border:1px solid #bbb;padding:2px 7px;text-align:right}
td:first-child,th:first-child,td.s{text-align:left}th{background:#eee}
figure{display:block;margin:0.6em 0;max-width:100%}
figure.half{display:inline-block;vertical-align:top;max-width:49%;margin-right:0.5%}
img{max-width:100%;height:auto}
figcaption,.caption{font-size:12.5px;color:#444;margin:0.2em 0 0.9em 0}
.note{color:#666;font-size:12px}
.error{background:#fdd;border:1px solid #c66;padding:0.5em}
.summary{background:#f4f7fb;border:1px solid #c9d6e8;padding:0.4em 1em}
.verdict{font-size:16px}.caveat{background:#fff6e0;border-left:4px solid #e0a000;
padding:0.3em 0.8em;font-size:13px}nav a{margin-right:1em}
.cols table{display:inline-table;vertical-align:top;margin-right:1.5em}
pre{background:#f6f6f6;padding:0.8em;overflow:auto;font-size:12px;white-space:pre-wrap}"""

#: Marks the page once every image has decoded (checked by the browser test).
IMAGES_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.dataset.imagesOk = ok ? 'true' : 'false';
  document.body.dataset.imagesLoaded = String(imgs.filter(
    function (i) { return i.complete && i.naturalWidth > 0; }).length);
  document.body.dataset.imagesTotal = String(imgs.length);
});
</script>"""


def page(parts: Sequence[str], nav: Sequence[tuple[str, str]], prov: dict) -> str:
    """The whole document: header, navigation, sections, provenance."""
    links = "".join(f'<a href="#{sid}">{esc(t)}</a>' for sid, t in nav)
    links += '<a href="#provenance">Provenance</a>'
    cold = prov.get("cold_wall_s")
    times = f"this run {prov['wall_s']:.1f} s"
    if cold:
        times += f"; cold run (empty store and cache) {cold['wall_s']:.0f} s on " \
                 f"{cold.get('created', '?')[:10]}, load average {cold.get('load_average', '?')}"
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<title>foldq report</title>"
        f"<style>{CSS}</style></head><body><h1>foldq report</h1>"
        f"<p class='note'>{esc(prov['created'])}, code {esc(str(prov['code_version']))}, "
        f"{esc(times)}</p>"
        f"<nav>{links}</nav>"
        + "".join(parts)
        + section("provenance", "Provenance",
                  caption("Configuration, seeds, versions and how each section was produced "
                          "(computed in this run, or reused from the cache).")
                  + "<pre id='provenance-json'>" + esc(dumps_json(prov))
                  + "</pre>")
        + IMAGES_SCRIPT + "</body></html>"
    )


def page_height_estimate(text: str) -> int:
    """A window height (px) that fits the whole page (screenshots capture the viewport)."""
    n_img = len(re.findall(r"<img ", text))
    n_rows = len(re.findall(r"<tr>", text))
    n_lines = text.count("\n")
    n_par = len(re.findall(r"<p", text))
    return int(min(20000, max(3000, 1400 + 330 * n_img + 21 * n_rows + 15 * n_lines
                              + 18 * n_par)))
