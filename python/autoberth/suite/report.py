"""A suite's static HTML report: ``report.html`` beside ``suite.csv`` (docs/suite.md).

One self-contained file: inline CSS and a few lines of plain JavaScript (click a column header to
sort the table, again to reverse), no external resource and no network, so it opens from
``file://`` with no server. Each run's name links to its picture ``runs/<run>/run.png`` (a path
relative to the report). The table of runs fits a window 1280 px wide, or scrolls inside its own
box (never the page sideways), with the failure column third, in view. Every run that failed or
did not dock has its own section below the table with its reason and, when the run got as far as
drawing one, its picture inline.
"""
from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

__all__ = ["REPORT_COLUMNS", "SUMMARY_LABELS", "format_value", "render_report", "write_report"]

#: Labels of the summary figures, in the order the reports show them.
SUMMARY_LABELS = (
    ("runs", "runs"),
    ("ok", "ok (docked, no contact)"),
    ("failed", "failed"),
    ("success_rate", "success rate"),
    ("contacts", "contacts"),
    ("traffic_margin_broken", "runs that broke the traffic margin"),
    ("min_traffic_clearance_m_min", "closest moving vessel, hull to hull, min (m)"),
    ("errors", "errors and timeouts"),
    ("scenario_errors", "scenario files that did not load"),
    ("final_position_error_m_median", "final position error median (m)"),
    ("final_position_error_m_p95", "final position error p95 (m)"),
    ("final_heading_error_deg_median", "final heading error median (deg)"),
    ("final_heading_error_deg_p95", "final heading error p95 (deg)"),
    ("time_to_dock_s_median", "time to dock median (s)"),
    ("min_clearance_m_min", "minimum clearance, min (m)"),
    ("min_clearance_m_median", "minimum clearance, median (m)"),
    ("cross_track_rms_m_median", "cross-track error, median of RMS (m)"),
    ("accel_rms_ms2_median", "acceleration, median of RMS (m/s²)"),
    ("accel_max_ms2_max", "acceleration, max (m/s²)"),
    ("yaw_accel_rms_rads2_median", "yaw acceleration, median of RMS (rad/s²)"),
    ("yaw_accel_max_rads2_max", "yaw acceleration, max (rad/s²)"),
    ("solve_ms_median_median", "solve time, median of per-run medians (ms)"),
    ("solve_ms_p95_max", "solve time, max of per-run p95 (ms)"),
    ("solve_ms_p99_max", "solve time, max of per-run p99 (ms)"),
    ("solve_share_over_5ms", "share of all solves above 5 ms (the pooled p99 is under 5 ms if ≤ 0.01)"),
    ("score_mean", "mean score (0-100)"),
)


def format_value(key: str, value) -> str:
    """A cell or summary value as text (shared by suite.md and report.html)."""
    if value is None:
        return ""
    if key == "success_rate":
        return f"{100 * value:.1f} %"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1e5 else f"{value:.4g}"
    return str(value)

#: The table's columns (every column is in suite.csv).
REPORT_COLUMNS = (
    ("run", "run"),
    ("status", "status"),
    ("failure", "failure"),
    ("reason", "reason"),
    ("time_to_dock_s", "time s"),
    ("final_position_error_m", "pos err m"),
    ("final_heading_error_deg", "heading err deg"),
    ("min_clearance_m", "min clearance m"),
    ("min_traffic_clearance_m", "closest vessel m"),
    ("traffic_margin_broken", "traffic margin broken"),
    ("encounter_class", "encounter"),
    ("cross_track_rms_m", "cross-track RMS m"),
    ("accel_rms_ms2", "accel RMS m/s²"),
    ("accel_max_ms2", "accel max m/s²"),
    ("yaw_accel_rms_rads2", "yaw accel RMS rad/s²"),
    ("replans", "re-plans"),
    ("solve_ms_median", "solve median ms"),
    ("solve_ms_p95", "solve p95 ms"),
    ("score", "score"),
    ("wall_s", "wall s"),
    ("source", "file"),
)

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.5em; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 6px; text-align: right; }
td.text, th.text { text-align: left; }
.table-box { max-width: 100%; max-height: 85vh; overflow: auto; border: 1px solid #ccc; }
.table-box table { width: 100%; }
#runs th, #runs td { padding: 3px 4px; }
#runs th { font-weight: 600; vertical-align: bottom; }
#runs td:first-child { min-width: 6em; max-width: 16em; overflow-wrap: anywhere; }
#runs td.failure { min-width: 11em; max-width: 24em; overflow-wrap: anywhere; }
#runs td.source { max-width: 8em; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
thead th { background: #e8eef4; cursor: pointer; user-select: none; position: sticky; top: 0; z-index: 1; }
thead th[aria-sort="ascending"]::after { content: " \\25B2"; }
thead th[aria-sort="descending"]::after { content: " \\25BC"; }
tr.failed td { background: #fde8e8; } tr.error td { background: #fff3cd; }
tr.ok td.status { color: #176b2c; font-weight: bold; }
table.summary td:first-child { text-align: left; }
.failure { margin: 1em 0 2em; } .failure img { max-width: 100%; border: 1px solid #ccc; }
.reason { font-family: ui-monospace, monospace; background: #f6f6f6; padding: 4px 6px; }
"""

_SCRIPT = """
(function () {
  var table = document.getElementById("runs");
  var heads = table.tHead.rows[0].cells;
  function key(cell, numeric) {
    var v = cell.getAttribute("data-v");
    if (!numeric) return v;
    return v === "" ? NaN : parseFloat(v);
  }
  function sortBy(col) {
    var th = heads[col], numeric = th.getAttribute("data-num") === "1";
    var asc = th.getAttribute("aria-sort") !== "ascending";
    var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a.cells[col], numeric), y = key(b.cells[col], numeric);
      if (numeric) {                       // empty cells last, whatever the direction
        if (isNaN(x) || isNaN(y)) return isNaN(x) - isNaN(y);
        return asc ? x - y : y - x;
      }
      return asc ? x.localeCompare(y) : y.localeCompare(x);
    });
    for (var i = 0; i < heads.length; i++) heads[i].removeAttribute("aria-sort");
    th.setAttribute("aria-sort", asc ? "ascending" : "descending");
    rows.forEach(function (r) { body.appendChild(r); });
  }
  for (var i = 0; i < heads.length; i++) {
    (function (col) { heads[col].addEventListener("click", function () { sortBy(col); }); })(i);
  }
})();
"""


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


def _picture(out: Path, run: str) -> str | None:
    """The report-relative URL of the run's run.png, or None if it has none."""
    if (out / "runs" / run / "run.png").is_file():
        return f"runs/{quote(run)}/run.png"
    return None


def _cell(key: str, row: dict, out: Path) -> str:
    value = row.get(key)
    numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
    if numeric and isinstance(value, (int, float)):  # (the second test narrows the type)
        sort_key = repr(float(value)) if math.isfinite(value) else ""
    else:
        sort_key = "" if value is None else str(value)
    text = _esc(format_value(key, value))
    title = ""
    if key == "run" and (pic := _picture(out, str(value))):
        text = f'<a href="{_esc(pic)}">{text}</a>'
    elif key == "source" and value:  # the file's name; its whole path on hover (and in suite.csv)
        text, title = _esc(Path(str(value)).name), f' title="{_esc(value)}"'
    classes = [c for c in ("text" if not numeric else "",
                           key if key in ("status", "failure", "source") else "") if c]
    cls = f' class="{" ".join(classes)}"' if classes else ""
    return f'<td{cls}{title} data-v="{_esc(sort_key)}">{text}</td>'


def _is_numeric_column(key: str, rows: Sequence[dict]) -> bool:
    values = [r.get(key) for r in rows if r.get(key) is not None]
    return bool(values) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def render_report(rows: Sequence[dict], summary: dict, out: str | Path, title: str = "autoberth suite") -> str:
    """The report's HTML text. ``out`` is the suite folder (where the report goes): pictures are
    linked relative to it, and only those that exist."""
    out = Path(out)
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{_esc(title)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
        f"<h1>{_esc(title)}</h1>",
        ('<p>One row per run. Click a column header to sort. Every column is in '
         '<a href="suite.csv">suite.csv</a>; the summary is in <a href="summary.json">summary.json</a>.</p>'),
        "<h2>Summary</h2>", '<table class="summary"><tbody>',
    ]
    for key, label in SUMMARY_LABELS:
        parts.append(f"<tr><td>{_esc(label)}</td><td>{_esc(format_value(key, summary.get(key)) or '—')}</td></tr>")
    parts += ["</tbody></table>", "<h2>Runs</h2>",
              '<div class="table-box" id="runs-box"><table id="runs"><thead><tr>']
    for key, label in REPORT_COLUMNS:
        numeric = _is_numeric_column(key, rows)
        cls = "" if numeric else ' class="text"'
        parts.append(f'<th data-key="{_esc(key)}" data-num="{int(numeric)}"{cls} '
                     f'title="click to sort">{_esc(label)}</th>')
    parts.append("</tr></thead><tbody>")
    for r in rows:
        parts.append(f'<tr class="{_esc(r.get("status", ""))}">'
                     + "".join(_cell(key, r, out) for key, _ in REPORT_COLUMNS) + "</tr>")
    parts.append("</tbody></table></div>")
    failures = [r for r in rows if r.get("status") != "ok"]
    parts.append(f"<h2>Failures ({len(failures)})</h2>")
    if not failures:
        parts.append("<p>None: every run docked without contact.</p>")
    for r in failures:
        run = str(r.get("run", ""))
        parts.append(f'<div class="failure" id="failure-{_esc(run)}"><h3>{_esc(run)}</h3>'
                     f'<p>{_esc(r.get("source", ""))}</p><p class="reason">{_esc(r.get("failure", ""))}</p>')
        if pic := _picture(out, run):
            parts.append(f'<img src="{_esc(pic)}" alt="{_esc(run)}: run.png">')
        else:
            parts.append("<p>No picture: the run ended before it had a trajectory.</p>")
        parts.append("</div>")
    broken = [r for r in rows if r.get("traffic_margin_broken")]
    if broken:  # docked or not: a run that came closer to a moving vessel than traffic_margin
        parts.append(f"<h2>Traffic margin broken ({len(broken)})</h2><ul>")
        parts += [f'<li><b>{_esc(r.get("run", ""))}</b> (margin '
                  f'{_esc(format_value("m", r.get("traffic_margin_m")))} m): '
                  f'{_esc(r["traffic_margin_broken"])}</li>' for r in broken]
        parts.append("</ul>")
    parts += [f"<script>{_SCRIPT}</script>", "</body>", "</html>"]
    return "\n".join(parts) + "\n"


def write_report(rows: Sequence[dict], summary: dict, out: str | Path) -> Path:
    """Write ``out/report.html`` and return its path."""
    path = Path(out) / "report.html"
    path.write_text(render_report(rows, summary, out), encoding="utf-8")
    return path
