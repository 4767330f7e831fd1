"""``analysis/report.html``: the report as one self-contained page that opens offline from disk.

The Markdown report (:mod:`harness.analysis.report`) rendered by markdown-it-py with raw HTML off
(a table's text can never become markup), its figures embedded, every table sortable (click a
header; ``#sort=TABLE:COLUMN:asc`` in the address sorts on load), a table of every cell, and a 3D
view of each cell's reconstruction (:mod:`harness.analysis.viewer`) drawn by plotly.js, inlined
from the plotly package's offline bundle, so no server and no network are needed. A page with
no model to draw (a committed results folder keeps tables, not models) carries no viewer code.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

from harness.analysis.load import ERROR, Results

PAGE_NAME = "report.html"

#: Columns of the cells table, where the table has them (the swept axes come after the seed).
CELL_COLUMNS = ("status", "failure_stage", "registered", "n_views", "first3_features", "first3_putative",
                "first3_inliers", "first3_pct_inliers", ERROR)

STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 0; color: #222; background: #fff; }
nav { position: sticky; top: 0; background: #f4f4f4; border-bottom: 1px solid #ccc; padding: 6px 16px; z-index: 2; }
nav a { margin-right: 14px; }
main { max-width: 1100px; margin: 0 16px 48px; }
table { border-collapse: collapse; margin: 8px 0 16px; font-size: 13px; display: block; overflow-x: auto; max-width: 100%; }
td { white-space: nowrap; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #eee; cursor: pointer; user-select: none; }
th[aria-sort=ascending]::after { content: " \\25B2"; } th[aria-sort=descending]::after { content: " \\25BC"; }
td:first-child, th:first-child { text-align: left; }
img { max-width: min(100%, 760px); }
figure { margin: 8px 0 20px; } figcaption { font-size: 12px; color: #555; max-width: 760px; }
#plot { height: 560px; border: 1px solid #ccc; }
#viewer-note { font-size: 13px; color: #444; }
#images a { margin-right: 6px; font-size: 12px; }
tr.failed td { color: #a0a; }
"""

SCRIPT = """
function cellValue(td) {
  const v = (td.dataset.v !== undefined ? td.dataset.v : td.textContent).trim();
  const n = parseFloat(v);
  return /^[-+]?(\\d|\\.\\d)/.test(v) && !isNaN(n) ? {n: n} : {s: v.toLowerCase()};
}
function sortTable(table, col, dir) {
  const body = table.tBodies[0];
  if (!body) return;
  const rows = Array.from(body.rows);
  rows.sort((a, b) => {
    const x = cellValue(a.cells[col]), y = cellValue(b.cells[col]);
    let c = (x.n !== undefined && y.n !== undefined) ? x.n - y.n
          : x.n !== undefined ? -1 : y.n !== undefined ? 1 : (x.s < y.s ? -1 : x.s > y.s ? 1 : 0);
    return dir === 'desc' ? -c : c;
  });
  rows.forEach(r => body.appendChild(r));
  Array.from(table.tHead.rows[0].cells).forEach((th, i) =>
    th.setAttribute('aria-sort', i === col ? (dir === 'asc' ? 'ascending' : 'descending') : 'none'));
}
document.querySelectorAll('table').forEach((t, k) => {
  if (!t.id) t.id = 'table-' + k;
  if (!t.tHead) return;
  Array.from(t.tHead.rows[0].cells).forEach((th, i) => {
    th.tabIndex = 0;
    const go = () => sortTable(t, i, th.getAttribute('aria-sort') === 'ascending' ? 'desc' : 'asc');
    th.addEventListener('click', go);
    th.addEventListener('keydown', e => { if (e.key === 'Enter') go(); });
  });
});
const views = JSON.parse(document.getElementById('views').textContent);
function traces(v) {
  const pts = (xyz, name, size, color) => ({type: 'scatter3d', mode: 'markers', name: name,
    x: xyz[0], y: xyz[1], z: xyz[2], marker: {size: size, color: color}, hoverinfo: 'skip'});
  const t = [pts(v.xyz, 'sparse points (' + v.xyz[0].length + ' of ' + v.points + ')', 1.6, v.rgb),
    {type: 'scatter3d', mode: 'lines', name: 'cameras (' + v.cameras + ')', x: v.frusta[0], y: v.frusta[1],
     z: v.frusta[2], line: {color: '#1f77b4', width: 2}, connectgaps: false, hoverinfo: 'skip'}];
  if (v.dense) t.push(pts(v.dense.xyz, 'dense points (' + v.dense.xyz[0].length + ' drawn)', 1.2, v.dense.rgb));
  if (v.truth_centres) t.push(Object.assign(pts(v.truth_centres, 'true camera centres', 3, '#d62728'),
                                            {marker: {size: 3, color: '#d62728', symbol: 'diamond-open'}}));
  if (v.scan) t.push(pts(v.scan, v.scan_name || 'truth', 1, '#e0a000'));
  return t;
}
function show(i) {
  const v = views[i];
  if (!v) return;
  document.getElementById('cell-pick').value = String(i);
  document.getElementById('viewer-note').textContent = v.cell_id + ': drawn in ' + v.frame + '.';
  const links = document.getElementById('images');
  links.textContent = 'images: ';
  v.images.forEach(([name, href]) => {
    const a = document.createElement('a'); a.href = href; a.textContent = name; links.appendChild(a);
  });
  Plotly.react('plot', traces(v), {margin: {l: 0, r: 0, t: 0, b: 0}, scene: {aspectmode: 'data'},
    legend: {x: 0, y: 1}, uirevision: v.cell_id}, {displaylogo: false, responsive: true});
}
if (views.length) {
  const pick = document.getElementById('cell-pick');
  pick.addEventListener('change', () => show(Number(pick.value)));
  document.querySelectorAll('a[data-view]').forEach(a =>
    a.addEventListener('click', () => show(Number(a.dataset.view))));
  show(0);
}
function fromHash() {
  const h = decodeURIComponent(location.hash.slice(1));
  const sort = /^sort=([\\w-]+):(\\d+):(asc|desc)$/.exec(h);
  if (sort) { const t = document.getElementById(sort[1]); if (t) sortTable(t, Number(sort[2]), sort[3]); }
  const cell = /^cell=(.+)$/.exec(h);
  if (cell) { const i = views.findIndex(v => v.cell_id === cell[1]); if (i >= 0) { show(i);
    document.getElementById('viewer').scrollIntoView(); } }
}
window.addEventListener('hashchange', fromHash);
fromHash();
const plot = document.getElementById('plot');
if (plot) document.body.dataset.plotTop = String(Math.round(plot.getBoundingClientRect().top + window.scrollY));
document.body.dataset.errors = String(window.harnessErrors.length);
document.body.dataset.ready = 'yes';
"""


def _markdown_html(text: str) -> str:
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark", {"html": False}).enable("table").render(text)


def _embed_figures(body: str, figures_dir: Path) -> str:
    """Each ``<img src="figures/NAME.png">`` of the report as an embedded PNG with its PDF's link;
    only files of ``figures_dir`` by their plain name, nothing else is read."""
    import re

    def one(m) -> str:
        name = html.unescape(m.group(1))
        path = figures_dir / Path(name).name
        if Path(name).name != name or not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        pdf = path.with_suffix(".pdf")
        link = f' (<a href="figures/{html.escape(pdf.name)}">PDF</a>)' if pdf.is_file() else ""
        return (f'<img src="data:image/png;base64,{data}" alt="{m.group(2)}">'
                f'<br><small>{html.escape(name)}{link}</small>')

    return re.sub(r'<img src="figures/([^"]+)" alt="([^"]*)"\s*/?>', one, body)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def cells_table(results: Results, drawable: dict[str, int]) -> str:
    """Every cell as a sortable table row, with a link to its 3D view where it has one."""
    t = results.table
    axes = [a for a in results.axes if a.column in t.columns]
    cols = [c for c in CELL_COLUMNS if c in t.columns]
    head = ["cell", "seed", *[a.path for a in axes], *cols, "3D"]
    rows = []
    for r in t.to_dict(orient="records"):
        cells = [r["cell_id"], r["seed"], *[a.label(r[a.column]) for a in axes], *[r.get(c) for c in cols]]
        tds = "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in cells)
        k = drawable.get(r["cell_id"])
        view = f'<a href="#viewer" data-view="{k}">view</a>' if k is not None else "–"
        cls = ' class="failed"' if r.get("status") != "ok" else ""
        rows.append(f"<tr{cls}>{tds}<td>{view}</td></tr>")
    ths = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    return (f'<table id="cells-table"><thead><tr>{ths}</tr></thead><tbody>{"".join(rows)}</tbody></table>')


def _script_json(data) -> str:
    """JSON inside a ``<script>`` element: no ``<`` can close it."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def write_page(results: Results, report_md: Path, out: Path, views: list[dict] | None = None) -> Path:
    """Write ``out/report.html`` from the Markdown report and the cells' views; returns its path."""
    from harness.store.layout import atomic_write_text

    body = _embed_figures(_markdown_html(report_md.read_text()), out / "figures")
    views = views or []
    drawable = {v["cell_id"]: k for k, v in enumerate(views)}
    if views:
        from plotly.offline import get_plotlyjs

        options = "".join(f'<option value="{k}">{html.escape(v["cell_id"])}</option>' for k, v in enumerate(views))
        viewer = (f'<p><label>cell <select id="cell-pick">{options}</select></label> '
                  f'(drag to turn, scroll to zoom; or pick a cell in the table above)</p>'
                  f'<p id="viewer-note"></p><div id="plot"></div><p id="images"></p>')
        plotly = f"<script>{get_plotlyjs()}</script>"
    else:
        viewer = ("<p>No reconstruction to draw: this folder holds no cell model (committed results keep "
                  "the tables and figures; run the sweep to make the models, then <code>harness analyze</code>).</p>"
                  '<select id="cell-pick" hidden></select><p id="viewer-note"></p><p id="images"></p>')
        plotly = ""
    title = html.escape(f"harness: {results.sweep.name}")
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<script>window.harnessErrors = []; window.addEventListener('error', e => harnessErrors.push(String(e.message)));</script>
<style>{STYLE}</style></head>
<body>
<nav><a href="#top">report</a><a href="#cells">cells</a><a href="#viewer">3D</a></nav>
<main id="top">
{body}
<h2 id="cells">Cells</h2>
<p>{len(results.table)} cells; click a header to sort.</p>
{cells_table(results, drawable)}
<h2 id="viewer">Reconstructions in 3D</h2>
{viewer}
</main>
<script type="application/json" id="views">{_script_json(views)}</script>
{plotly}
<script>{SCRIPT}</script>
</body></html>
"""
    path = out / PAGE_NAME
    atomic_write_text(path, page)
    return path

