"""The report's two pages: report.md (figures as files under figures/) and one self-contained
HTML page (styles inline, every image a data: URI, links only to anchors), each a title, the
contents and the sections rendered by `inon.report.render`."""

from __future__ import annotations

from inon.report.document import Section
from inon.report.render import escape, html_section, markdown_section

TITLE = "inon — results report"
SUBTITLE = (
    "A reproduction of Scalise et al., “Improving Robot Success Detection using Static Object "
    "Data” (IROS 2019): did the dropped object land IN or ON the other one?"
)

CSS = """
:root { --ink:#1f2933; --muted:#616e7c; --line:#d9e2ec; --soft:#f5f7fa; --accent:#2f5d8a;
  --beat:#e3f6e8; --beat-ink:#17603a; --right:#dbe8fb; --wrong:#fadcdc; }
* { box-sizing:border-box; }
body { margin:0; font:15px/1.5 -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial,
  sans-serif; color:var(--ink); background:#fff; }
header { background:linear-gradient(120deg,#1d3b5c,#2f5d8a); color:#fff; padding:28px 0 22px; }
.wrap { max-width:1280px; margin:0 auto; padding:0 32px; }
header h1 { margin:0 0 6px; font-size:28px; font-weight:650; letter-spacing:.2px; }
header p { margin:0; opacity:.9; max-width:900px; }
header .chips { margin-top:14px; display:flex; flex-wrap:wrap; gap:8px; }
header .chip { background:rgba(255,255,255,.14); border:1px solid rgba(255,255,255,.25);
  border-radius:999px; padding:3px 12px; font-size:13px; }
nav.toc { background:var(--soft); border:1px solid var(--line); border-radius:10px;
  padding:14px 22px; margin:24px 0; }
nav.toc h2 { margin:0 0 6px; font-size:15px; text-transform:uppercase; letter-spacing:.8px;
  color:var(--muted); border:0; padding:0; }
nav.toc ol { margin:0; padding-left:22px; columns:2; column-gap:40px; }
nav.toc li { margin:2px 0; }
nav.toc .off { color:var(--muted); }
a { color:var(--accent); text-decoration:none; } a:hover { text-decoration:underline; }
section { margin:34px 0; }
h2 { font-size:21px; margin:0 0 12px; padding-bottom:6px; border-bottom:2px solid var(--line); }
h3 { font-size:16px; margin:20px 0 8px; }
code { font:12.5px ui-monospace, SFMono-Regular, Menlo, monospace; background:var(--soft);
  padding:1px 5px; border-radius:4px; word-break:break-all; }
p.note, .omitted { color:var(--muted); font-size:14px; }
.omitted { background:var(--soft); border-left:4px solid var(--line); padding:8px 14px; }
p.summary { font-weight:600; }
table { border-collapse:collapse; margin:10px 0 18px; font-size:14px; }
th, td { border-bottom:1px solid var(--line); padding:5px 10px; vertical-align:middle; }
thead th { background:var(--soft); font-weight:600; text-align:center; font-size:13px; }
th.group { border-bottom:2px solid var(--accent); color:var(--accent); }
table.results td.num { text-align:right; font-variant-numeric:tabular-nums; white-space:nowrap; }
table.results th.model { text-align:left; font-weight:500; white-space:nowrap; }
table.results th.fold { background:var(--soft); text-transform:uppercase; font-size:12px;
  letter-spacing:.8px; color:var(--muted); }
table.results tr.baseline th.model, table.results tr.baseline td { color:var(--muted); }
td.paper, th.paper { background:#fafafa; color:#52606d; border-right:2px solid var(--line); }
td.beat { background:var(--beat); color:var(--beat-ink); font-weight:650; }
.sd { color:var(--muted); font-weight:400; font-size:12px; }
.delta { font-size:10.5px; margin-left:3px; font-weight:600; }
td.beat .delta { color:var(--beat-ink); }
table.plain td, table.plain th { text-align:left; font-size:13px; }
ul.facts { font-size:14px; padding-left:20px; }
.beat-chip { background:var(--beat); color:var(--beat-ink); padding:0 6px; border-radius:4px;
  font-weight:650; }
.right-chip { background:var(--right); padding:0 6px; border-radius:4px; }
.wrong-chip { background:var(--wrong); padding:0 6px; border-radius:4px; }
figure { margin:12px 0 22px; }
figcaption { color:var(--muted); font-size:13px; }
img.figure { max-width:min(100%, 1100px); height:auto; border:1px solid var(--line);
  border-radius:6px; }
table.disagree td { border-bottom:1px solid var(--line); }
table.disagree img.scan { width:240px; image-rendering:pixelated; border-radius:4px; }
table.disagree img.photo { width:150px; border-radius:4px; }
table.disagree td.words { max-width:420px; font-size:13px; }
table.disagree td.verdict, table.disagree td.truth { text-align:center; font-weight:600;
  white-space:nowrap; }
td.right { background:var(--right); } td.wrong { background:var(--wrong); }
.missing { color:var(--muted); font-style:italic; }
footer { color:var(--muted); font-size:13px; border-top:1px solid var(--line);
  padding:14px 0 30px; margin-top:40px; }
"""


def render_markdown(sections: list[Section], chips: list[str]) -> str:
    lines = [f"# {TITLE}", "", SUBTITLE, "", " · ".join(chips), "", "## Contents", ""]
    for number, section in enumerate(sections, 1):
        suffix = " (omitted)" if section.omitted else ""
        lines.append(f"{number}. [{section.title}](#{section.anchor}){suffix}")
    for section in sections:
        lines += ["", f'<a id="{section.anchor}"></a>', "", f"## {section.title}", ""]
        lines.append(markdown_section(section))
    return "\n".join(lines) + "\n"


def render_html(sections: list[Section], chips: list[str]) -> str:
    toc = "".join(
        f"<li class='off'><a href='#{s.anchor}'>{escape(s.title)}</a> (omitted)</li>"
        if s.omitted
        else f"<li><a href='#{s.anchor}'>{escape(s.title)}</a></li>"
        for s in sections
    )
    parts = []
    for section in sections:
        parts.append(
            f"<section id='{section.anchor}'><h2>{escape(section.title)}</h2>"
            f"{html_section(section)}</section>"
        )
    chip_html = "".join(f"<span class='chip'>{escape(chip)}</span>" for chip in chips)
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{escape(TITLE)}</title><style>{CSS}</style></head><body>"
        f"<header><div class='wrap'><h1>{escape(TITLE)}</h1><p>{escape(SUBTITLE)}</p>"
        f"<div class='chips'>{chip_html}</div></div></header>"
        f"<main class='wrap'><nav class='toc'><h2>Contents</h2><ol>{toc}</ol></nav>"
        + "".join(parts)
        + "<footer>Generated by <code>inon report build</code>. Numbers: the results JSON "
        "beside this file; figures: figures/.</footer></main></body></html>\n"
    )
