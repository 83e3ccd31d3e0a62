"""The leaderboard as text tables: Markdown, CSV and LaTeX (booktabs), each cell escaped for its format.

Run names, asset names and descriptions come from summary files (data from anywhere): a CSV cell that a spreadsheet
would read as a formula (a leading ``=``, ``+``, ``-``, ``@``, tab or carriage return) is prefixed with ``'`` (the
OWASP rule), a Markdown cell has its pipes and newlines escaped, a LaTeX cell its special characters.
"""
from __future__ import annotations

import csv
import io
import math
import re

from .paper import PAPER_COLUMNS, PAPER_TABLES, citation_line, paper_cells

CONVENTIONS = ("LPIPS (AlexNet, v0.1), PSNR and SSIM on stored sRGB composited over the protocol's background; "
               "Chamfer: mean of the two mean point-to-mesh distances (normalised units, largest extent 1), F-score "
               "at the protocol's threshold; CVCS on the pixels the input view reaches")
TABLE_NOTE = ("Rows by mean rank over the metrics (upper bounds last). Bold: best measured value, underlined: second "
              "(ties: all). p: paired permutation test (and sign test) of the per-asset differences against the best row.")
COLUMN_LABELS = {"lpips": "LPIPS", "psnr": "PSNR", "ssim": "SSIM", "chamfer": "Chamfer", "cvcs": "CVCS"}


def fmt(v, dec) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{dec}f}"


def fmt_p(p) -> str:
    return "–" if p is None or not math.isfinite(p) else ("<0.001" if p < 0.001 else f"{p:.3f}")


def arrow(metric: dict) -> str:
    return "↑" if metric["direction"].startswith("higher") else "↓"


def caption(board: dict) -> str:
    """The line the report carries once: protocol, metric conventions, toolkit version, what the means are."""
    p = board["protocol"]
    return (f"Protocol {p.get('name')} ({p.get('resolution')} px; ground truth {p.get('spp')} spp "
            f"{p.get('sampler', 'independent')}; over {p.get('background')}; Chamfer/F on {p.get('chamfer_samples')} "
            f"samples, F at {p.get('fscore_threshold')}). {CONVENTIONS}. gceval {board['gceval']}, gcdata "
            f"{board['toolkit'].get('gcdata', '?')}, Mitsuba {board['toolkit'].get('mitsuba', '?')}. Means over the "
            f"{len(board['common_assets'])} assets every run scored, [95% bootstrap CI] ({board['bootstrap_resamples']} "
            f"resamples, seed {board['seed']}).")


def row_label(row: dict, variants: dict | None = None) -> str:
    label = (variants or {}).get(row["run"])
    return f"{label} ({row['run']})" if label else row["run"]


def nonfinite_note(v: dict) -> str:
    bad = v.get("nonfinite") or {}
    return f"non-finite on {', '.join(f'{a} ({x})' for a, x in bad.items())}: no mean, not ranked" if bad else ""


# -- Markdown -----------------------------------------------------------------------------------------------------
def md_cell(text) -> str:
    """A Markdown table cell: pipes and backslashes escaped, line breaks as spaces."""
    s = str(text).replace("\\", "\\\\").replace("|", "\\|")
    return re.sub(r"[\r\n]+", " ", s)


def markdown(board: dict, images: dict | None = None) -> str:
    out = ["# gceval leaderboard", "", md_cell(caption(board)), "", TABLE_NOTE, ""]
    if not board["protocols_agree"]:
        out += ["**Warning: the runs were made under different protocols; they are not comparable:**", ""]
        out += [f"- `{md_cell(d)}`" for d in board["protocol_differences"]] + [""]
    if board.get("nonfinite_values"):
        out += ["**Warning: non-finite metric values (not ranked on those metrics):**", ""]
        out += [f"- {md_cell(d)}" for d in board["nonfinite_values"]] + [""]
    for t in board["tables"].values():
        out += _md_table(t)
    for name, t in board["ablations"].items():
        out += _md_table(t, title=f"Ablation: {name} (measured, reconstruction)")
    paper = board["paper"]
    out += ["## Reported by the paper (on the authors' test set, not comparable with the rows above)", "",
            paper["source"] + ". " + citation_line(paper), ""]
    for key in PAPER_TABLES:
        rows = paper[key]
        cols = [c for c in PAPER_COLUMNS if any(c in r for r in rows)]
        first = "method" if "method" in rows[0] else "variant"
        out += [f"**{key}**", "", "| " + first + " | " + " | ".join(COLUMN_LABELS[c] for c in cols) + " |",
                "|---" * (len(cols) + 1) + "|"]
        out += ["| " + md_cell(r[first]) + " | " + " | ".join(cells) + " |" for r, cells in zip(rows, paper_cells(rows, cols))]
        out.append("")
    if images:
        out += ["## Figures", ""] + [f"![{md_cell(k)}]({v})" for k, v in images.items()] + [""]
    out += ["## Metric conventions (as the runs recorded them)", ""]
    out += [f"- **{md_cell(k)}**: {md_cell(v)}" for k, v in (board["protocol"].get("metric_conventions") or {}).items()]
    return "\n".join(out + [""])


def _md_table(t: dict, title: str | None = None) -> list[str]:
    mets = t["metrics"]
    out = [f"## {title or t['title']}", "",
           "| # | run | " + " | ".join(f"{m['label']} {arrow(m)}" for m in mets) + " | assets |",
           "|---" * (len(mets) + 3) + "|"]
    for row in t["rows"]:
        cells = []
        for m in mets:
            v = row["metrics"][m["key"]]
            s = fmt(v["mean"], m["decimals"])
            if v.get("best"):
                s = f"**{s}**"
            elif v.get("second"):
                s = f"<u>{s}</u>"
            if v["ci95"]:
                s += f" [{fmt(v['ci95'][0], m['decimals'])}, {fmt(v['ci95'][1], m['decimals'])}]"
            vb = v.get("vs_best")
            if vb:
                s += f" p={fmt_p(vb['p_permutation'])} (sign {fmt_p(vb['p_sign'])})"
            if v.get("nonfinite"):
                s += " ⚠ " + nonfinite_note(v)
            cells.append(md_cell(s))
        name = row_label(row, t.get("variants")) + \
            (" (upper bound: saw the ground truth; not ranked)" if row["upper_bound"] else "") + \
            (f" ({row['apart']})" if row.get("apart") else " (aligned to the ground truth)" if row.get("aligned")
             else "")
        flag = "" if not row["missing_from_common"] and not row["extra_assets"] else \
            f" ⚠ {len(row['extra_assets'])} assets outside the common set not used"
        out.append(f"| {row['rank'] or '–'} | {md_cell(name)} | " + " | ".join(cells) +
                   f" | {len(t['common_assets'])}{flag} |")
    return out + [""]


# -- CSV ----------------------------------------------------------------------------------------------------------
def csv_cell(v):
    """A CSV cell that no spreadsheet runs as a formula: text starting with = + - @ tab or CR gets a leading '."""
    if isinstance(v, str) and v[:1] in ("=", "+", "-", "@", "\t", "\r"):
        return "'" + v
    return v


def csv_text(board: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["table", "run", "rank", "upper_bound", "metric", "direction", "mean", "ci95_low", "ci95_high",
                "n_common", "mean_own_assets", "n_own", "best", "second", "metric_rank", "vs", "mean_difference",
                "p_permutation", "p_sign", "nonfinite", "protocol", "gceval"])
    tables = list(board["tables"].items()) + [(f"ablation_{k}", v) for k, v in board["ablations"].items()]
    for name, t in tables:
        for row in t["rows"]:
            for m in t["metrics"]:
                v = row["metrics"][m["key"]]
                vb = v.get("vs_best") or {}
                bad = ";".join(f"{a}={x}" for a, x in (v.get("nonfinite") or {}).items())
                w.writerow([csv_cell(c) for c in (
                    name, row["run"], row["rank"], row["upper_bound"], m["key"], m["direction"], v["mean"],
                    *(v["ci95"] or [None, None]), v["n"], v["mean_own_assets"], v["n_own"], v.get("best"),
                    v.get("second"), v.get("rank"), vb.get("against"), vb.get("mean_difference"),
                    vb.get("p_permutation"), vb.get("p_sign"), bad, board["protocol"].get("name"), board["gceval"])])
    return buf.getvalue()


# -- LaTeX --------------------------------------------------------------------------------------------------------
_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{",
        "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "<": r"\textless{}", ">": r"\textgreater{}",
        "–": "--", "°": r"\ensuremath{^\circ}", "±": r"\ensuremath{\pm}", "⚠": "(!)"}


def tex_escape(text) -> str:
    """LaTeX text: its special characters escaped; other non-ASCII characters dropped to '?' (pdflatex's default
    input cannot typeset every code point, and a name must never break the document)."""
    out = []
    for ch in str(text):
        if ch in _TEX:
            out.append(_TEX[ch])
        elif ch in "\r\n\t":
            out.append(" ")
        elif ord(ch) < 32:
            continue
        elif ord(ch) < 128:
            out.append(ch)
        else:
            out.append("?")
    return "".join(out)


def _tex_value(v: dict, dec: int, ci: str) -> str:
    if v["mean"] is None:
        return "--"
    s = f"{v['mean']:.{dec}f}"
    s = rf"\textbf{{{s}}}" if v.get("best") else (rf"\underline{{{s}}}" if v.get("second") else s)
    if v.get("ci95"):
        lo, hi = v["ci95"]
        if ci == "pm":
            s += rf"{{\scriptsize\,$\pm${max(v['mean'] - lo, hi - v['mean']):.{dec}f}}}"
        else:
            s += rf"{{\scriptsize\,[{lo:.{dec}f}, {hi:.{dec}f}]}}"
    return s


def latex_table(t: dict, board: dict, ci: str = "pm", title: str | None = None, label: str | None = None) -> str:
    """One booktabs table (a ``table`` float) of a leaderboard table, scaled down to the text width where it is
    wider; ``ci``: ``pm`` (± the larger half-width of the 95% CI) or ``brackets`` ([low, high])."""
    mets = t["metrics"]
    arrows = {"↑": r"$\uparrow$", "↓": r"$\downarrow$"}
    head = " & ".join([r"\#", "Method"] + [f"{tex_escape(m['label'])} {arrows[arrow(m)]}" for m in mets])
    lines = [r"\begin{table}[t]", r"\centering", r"\small", r"\setlength{\tabcolsep}{3.5pt}",
             # set in a box first: a table wider than the text is scaled down to the text width (graphicx)
             r"\setbox0=\hbox{\begin{tabular}{r l " + "r" * len(mets) + "}",
             r"\toprule", head + r" \\", r"\midrule"]
    upper = False
    for row in t["rows"]:
        if row["upper_bound"] and not upper:
            lines.append(r"\midrule")
            upper = True
        name = tex_escape(row_label(row, t.get("variants"))) + (r"$^\dagger$" if row["upper_bound"] else "")
        cells = [str(row["rank"]) if row["rank"] else "--", name] + \
            [_tex_value(row["metrics"][m["key"]], m["decimals"], ci) for m in mets]
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}}%",
              r"\ifdim\wd0>\linewidth\resizebox{\linewidth}{!}{\usebox0}\else\usebox0\fi",
              rf"\caption{{{tex_escape(title or t['title'])}. "
              + ("Mean $\\pm$ half-width of the 95\\% bootstrap CI over assets. " if ci == "pm" else
                 "Mean [95\\% bootstrap CI over assets]. ")
              + r"\textbf{Bold}: best, \underline{underlined}: second. "
              + (r"$^\dagger$ saw the ground truth (upper bound, not ranked). " if upper else "") + "}"]
    if label:
        lines.append(rf"\label{{{label}}}")
    lines.append(r"\end{table}")
    return "\n".join(lines)


def latex(board: dict, ci: str = "pm") -> str:
    """leaderboard.tex: every measured table as booktabs floats, for ``\\input`` into a document that loads booktabs
    and graphicx (the protocol caption once, as a comment and a footnote-sized paragraph before the first table)."""
    parts = ["% gceval leaderboard -- needs \\usepackage{booktabs,graphicx} in the preamble; \\input{leaderboard.tex}",
             r"{\footnotesize\noindent " + tex_escape(caption(board)) + r"\par}"]
    for key, t in board["tables"].items():
        parts.append(latex_table(t, board, ci, label=f"tab:gceval-{key}"))
    for name, t in board["ablations"].items():
        parts.append(latex_table(t, board, ci, title=f"Ablation: {name} (measured, reconstruction)",
                                 label=f"tab:gceval-ablation-{name}"))
    return "\n\n".join(parts) + "\n"
