"""leaderboard.html: one self-contained page from a jinja2 template (``templates/leaderboard.html.j2``; every value
autoescaped): the tables by rank and sortable by any column (a few lines of inline script), the caption once, the
paper's block, the comparison figures and error maps, the azimuth plots, the 3D viewer and the per-asset table.
Images are PNG data URIs, scripts inline, three.js embedded (:mod:`.viewer`): nothing is fetched."""
from __future__ import annotations

import base64
import json
import math
from functools import lru_cache
from importlib import resources
from typing import cast

from .paper import PAPER_COLUMNS, PAPER_TABLES, citation_line, paper_cells
from .tables import COLUMN_LABELS, TABLE_NOTE, arrow, caption, fmt, fmt_p, nonfinite_note, row_label


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


@lru_cache(maxsize=1)
def _template():
    import jinja2

    env = jinja2.Environment(autoescape=True, trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    return env.from_string(resources.files(__package__).joinpath("templates", "leaderboard.html.j2")
                           .read_text(encoding="utf-8"))


def _sort_value(v) -> str:
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else repr(float(v))


def _cell(text: str, v: str | None = None, cls: str = "", **more) -> dict:
    return {"text": text, "v": v, "cls": cls, "ci": "", "p": "", "warn": "", "sub": "", "upper": False, "note": "",
            **more}


def table_view(t: dict, title: str | None = None) -> dict:
    """A leaderboard table as the template shows it: header cells and rows of cells (text, sort value, class)."""
    mets = t["metrics"]
    head = ["#", "run"] + [f"{m['label']} {arrow(m)}" for m in mets] + ["assets"]
    rows = []
    for row in t["rows"]:
        cells = [_cell(str(row["rank"] or "–"), _sort_value(row["rank"]), "num"),
                 _cell(row_label(row, t.get("variants")), None, "name", sub=row["describe"], upper=row["upper_bound"],
                       note=row.get("apart") or ("aligned to the ground truth" if row.get("aligned") else ""))]
        for m in mets:
            v = row["metrics"][m["key"]]
            vb = v.get("vs_best")
            cells.append(_cell(fmt(v["mean"], m["decimals"]), _sort_value(v["mean"]),
                               "best" if v.get("best") else ("second" if v.get("second") else ""),
                               ci=f"[{fmt(v['ci95'][0], m['decimals'])}, {fmt(v['ci95'][1], m['decimals'])}]"
                               if v["ci95"] else "",
                               p=f"p={fmt_p(vb['p_permutation'])} (sign {fmt_p(vb['p_sign'])})" if vb else "",
                               warn=nonfinite_note(v)))
        flag = f"⚠ {len(row['extra_assets'])} of its {row['assets']} assets outside the common set" \
            if row["extra_assets"] or row["missing_from_common"] else ""
        cells.append(_cell(str(len(t["common_assets"])), _sort_value(len(t["common_assets"])), "num", warn=flag))
        rows.append(cells)
    return {"title": title or t["title"], "head": head, "rows": rows}


def paper_view(paper: dict) -> list[dict]:
    out = []
    for key in PAPER_TABLES:
        rows = paper[key]
        first = "method" if "method" in rows[0] else "variant"
        cols = [c for c in PAPER_COLUMNS if any(c in r for r in rows)]
        out.append({"title": key, "head": [first] + [COLUMN_LABELS[c] for c in cols],
                    "rows": [[r[first]] + cells for r, cells in zip(rows, paper_cells(rows, cols))]})
    return out


def html_page(board: dict, figures: dict, viewer: dict | None, assets: list[dict]) -> str:
    """The page. ``figures``: {comparisons: [{asset, png, errors}], azimuth: [{metric, png}]}; ``viewer``: {asset,
    items, note, importmap, script, three} or None; ``assets``: per-asset rows {name, thumb, cells, mark}."""
    flagged = [r for r in board["runs"] if set(r["assets"]) != set(board["common_assets"])]
    subset_note = ("Ranked on the " + str(len(board["common_assets"])) + " assets every run scored; " +
                   "; ".join(f"{r['name']} also has {len(set(r['assets']) - set(board['common_assets']))} other "
                             f"assets (not used)" for r in flagged) + ".") if flagged else ""
    viewer_data = None
    if viewer and viewer["meshes"]:
        # JSON inside <script>: '<' escaped so no name can close the element
        viewer_data = json.dumps(viewer["meshes"]).replace("<", "\\u003c")
    import markupsafe

    shown = cast(dict, viewer)  # read below only where viewer_data is set, i.e. viewer is not None
    return _template().render(
        board=board, caption=caption(board), table_note=TABLE_NOTE,
        tables=[table_view(t) for t in board["tables"].values()],
        ablations=[table_view(t, f"Ablation: {name} (measured; reconstruction)", ) for name, t in board["ablations"].items()],
        paper=paper_view(board["paper"]), paper_source=board["paper"]["source"],
        citation=citation_line(board["paper"]), subset_note=subset_note, figures=figures,
        viewer=viewer, viewer_data=markupsafe.Markup(viewer_data) if viewer_data else None,
        importmap=markupsafe.Markup(shown["importmap"]) if viewer_data else None,
        viewer_js=markupsafe.Markup(shown["script"]) if viewer_data else None,
        assets=assets, conventions=(board["protocol"].get("metric_conventions") or {}),
        runs=board["runs"])
