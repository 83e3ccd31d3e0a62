"""`gceval leaderboard`: benchmark reports from any number of `gceval run` results -- Markdown, one self-contained
HTML page, CSV and JSON.

What a reader can trust:

* rows are ranked on the assets every compared run scored (the common subset); a run that covers fewer or other
  assets is flagged with what it lacks, never silently compared on its own set;
* each mean has a 95% percentile-bootstrap confidence interval over assets (seeded, ``n_boot`` resamples);
* every row is compared with the best row by the per-asset differences: a paired permutation test of the mean
  difference (two-sided, exact for small sets; scipy) and a sign test (exact binomial), so a gap that is noise shows
  as one;
* a run that saw the ground truth (``uses_ground_truth``: the oracle) is marked as an upper bound and not ranked;
* the paper's published numbers sit in a separate block, "reported on the authors' test set", never in a ranking;
* every table and figure carries the protocol, its metric conventions and the toolkit version that made it.

The ablation tables (trajectory, step) are built from runs named as ``gceval run`` names them (``ours-circular``,
``ours-step30``, ...; ``ours`` is zigzag at 60 degrees).
"""
from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcdata.errors import LayoutError

from . import __version__

#: (key, label, direction: +1 higher is better, -1 lower is better, decimals)
TABLES = {
    "reconstruction": [("lpips", "LPIPS", -1, 4), ("psnr", "PSNR", +1, 2), ("ssim", "SSIM", +1, 4),
                       ("chamfer", "Chamfer", -1, 4), ("fscore", "F-score", +1, 4)],
    "nvs": [("lpips", "LPIPS", -1, 4), ("psnr", "PSNR", +1, 2), ("ssim", "SSIM", +1, 4), ("cvcs", "CVCS", +1, 4)],
}
TABLE_TITLES = {"reconstruction": "Reconstruction (12 views; Chamfer and F-score in 3D)",
                "nvs": "Novel-view synthesis (6 views)"}

#: GarmentCrafter's published figures, "reported on the authors' test set" (never ranked with measured rows).
PAPER = {
    "source": "GarmentCrafter (Wang et al.), tables as published; reported on the authors' test set, not this one",
    "reconstruction": [
        {"method": "InstantMesh*", "lpips": 0.1848, "psnr": 19.14, "ssim": 0.7944, "chamfer": 0.0139},
        {"method": "CRM", "lpips": 0.2213, "psnr": 17.51, "ssim": 0.8131, "chamfer": 0.0127},
        {"method": "Hunyuan3D-1.0", "lpips": 0.2216, "psnr": 17.77, "ssim": 0.7794, "chamfer": 0.0121},
        {"method": "Garment3DGen", "chamfer": 0.0123},
        {"method": "GarmentCrafter", "lpips": 0.1190, "psnr": 22.36, "ssim": 0.8317, "chamfer": 0.0044},
    ],
    "nvs": [
        {"method": "Zero123++", "lpips": 0.1611, "psnr": 18.023, "ssim": 0.7979, "cvcs": 0.8957},
        {"method": "MVD-Fusion", "lpips": 0.1528, "psnr": 18.529, "ssim": 0.8026, "cvcs": 0.9090},
        {"method": "GarmentCrafter", "lpips": 0.1052, "psnr": 22.776, "ssim": 0.8557, "cvcs": 0.9512},
    ],
    "ablation_trajectory": [
        {"variant": "circular", "lpips": 0.1503, "psnr": 20.79, "ssim": 0.8130, "chamfer": 0.0054},
        {"variant": "zigzag", "lpips": 0.1454, "psnr": 21.22, "ssim": 0.8173, "chamfer": 0.0044},
    ],
    "ablation_step": [
        {"variant": "30", "ssim": 0.8044, "lpips": 0.1675, "psnr": 20.62, "chamfer": 0.0051},
        {"variant": "60", "ssim": 0.8066, "lpips": 0.1638, "psnr": 20.62, "chamfer": 0.0050},
        {"variant": "90", "ssim": 0.8003, "lpips": 0.1709, "psnr": 20.19, "chamfer": 0.0070},
        {"variant": "120", "ssim": 0.8053, "lpips": 0.1654, "psnr": 20.51, "chamfer": 0.0050},
    ],
    "ablation_pnvs": [
        {"variant": "P-NVS off", "lpips": 0.1195, "psnr": 21.512, "ssim": 0.8369, "cvcs": 0.9030},
        {"variant": "P-NVS on", "lpips": 0.1052, "psnr": 22.776, "ssim": 0.8557, "cvcs": 0.9512},
    ],
}
ABLATIONS = {"trajectory": [("zigzag", "ours"), ("circular", "ours-circular")],
             "step": [("30", "ours-step30"), ("60", "ours"), ("90", "ours-step90"), ("120", "ours-step120")]}


# -- aggregation ------------------------------------------------------------------------------------------------------
def bootstrap_ci(values, rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of the mean of ``values`` (resampled with replacement)."""
    v = np.asarray(values, np.float64)
    if len(v) == 0:
        return (math.nan, math.nan)
    if len(v) == 1:
        return (float(v[0]), float(v[0]))
    means = v[rng.integers(0, len(v), size=(n_boot, len(v)))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def paired_test(a, b, rng: np.random.Generator, n_resamples: int = 10000) -> dict:
    """Is the mean of the per-asset differences ``a - b`` different from 0? Two-sided p-values of a paired
    permutation test (each difference's sign flipped at random under the null; exact over all 2^n flips when that is
    at most ``n_resamples``: scipy.stats.permutation_test) and of the sign test (exact binomial over the non-zero
    differences). With n assets the permutation p cannot go below 2 / 2^n: 0.125 for 4 assets."""
    from scipy.stats import binomtest, permutation_test

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = a - b
    out = {"n": int(len(d)), "mean_difference": float(d.mean()) if len(d) else math.nan}
    if len(d) == 0:
        return {**out, "p_permutation": math.nan, "p_sign": math.nan}
    if np.all(d == 0) or len(d) == 1:  # one asset: both sign flips are as extreme (exactly p = 1)
        return {**out, "p_permutation": 1.0, "p_sign": 1.0}
    res = permutation_test((a, b), lambda x, y, axis=-1: np.mean(x - y, axis=axis), permutation_type="samples",
                           vectorized=True, n_resamples=n_resamples, alternative="two-sided", random_state=rng)
    nonzero = d[d != 0]
    p_sign = float(binomtest(int((nonzero > 0).sum()), len(nonzero), 0.5).pvalue)
    return {**out, "p_permutation": float(min(1.0, res.pvalue)), "p_sign": p_sign}


@dataclass
class Run:
    """One `gceval run` result as the leaderboard reads it."""

    name: str
    root: Path
    summary: dict
    values: dict = field(default_factory=dict)  # {table: {metric: {asset: value}}}

    @property
    def upper_bound(self) -> bool:
        return bool(self.summary.get("method", {}).get("uses_ground_truth"))

    @property
    def assets(self) -> set[str]:
        return {a for a, m in self.summary.get("assets", {}).items() if m.get("status", "complete") == "complete"}

    def describe(self) -> str:
        """The method's configuration in a line: completers, trajectory and step (else its spec)."""
        m = self.summary.get("method", {})
        d = m.get("describe") or {}
        comp = d.get("completers") or {}
        bits = [f"{k.replace('_', ' ')}: {v}" for k, v in comp.items() if isinstance(v, str)]
        bits += [f"{k.replace('_', ' ')} {v:g}" if isinstance(v, float) else f"{k.replace('_', ' ')} {v}"
                 for k, v in d.items() if k in ("trajectory", "step_deg") and isinstance(v, (str, int, float))]
        return ", ".join(bits) or m.get("spec", "")


def load_run(path: str | Path) -> Run:
    """A run from its folder (RESULTS/NAME) or its summary.json; LayoutError naming the file if unreadable."""
    p = Path(path)
    f = p if p.suffix == ".json" else p / "summary.json"
    try:
        summary = json.loads(f.read_text())
    except FileNotFoundError:
        raise LayoutError(f"{f}: not found (a `gceval run` results folder holds NAME/summary.json)") from None
    except (OSError, ValueError) as e:
        raise LayoutError(f"{f}: unreadable ({e})") from None
    if not str(summary.get("schema", "")).startswith("gceval-summary/"):
        raise LayoutError(f"{f}: not a gceval summary (schema {summary.get('schema')!r})")
    run = Run(summary.get("method", {}).get("name") or f.parent.name, f.parent, summary)
    for table, metrics in TABLES.items():
        run.values[table] = {}
        for key, *_ in metrics:
            vals = {}
            for aid, m in summary.get("assets", {}).items():
                v = (m.get(table) or {}).get(key)
                if m.get("status", "complete") == "complete" and v is not None and math.isfinite(v):
                    vals[aid] = float(v)
            run.values[table][key] = vals
    return run


def find_runs(paths: list[str | Path]) -> list[Run]:
    """Every run under ``paths``: a results folder (its NAME/summary.json), a run folder or a summary.json."""
    runs = []
    for p in map(Path, paths):
        if p.is_file() or (p / "summary.json").is_file():
            runs.append(load_run(p))
        elif p.is_dir():
            found = sorted(q.parent for q in p.glob("*/summary.json"))
            if not found:
                raise LayoutError(f"{p}: no NAME/summary.json below it (run `gceval run` first)")
            runs += [load_run(q) for q in found]
        else:
            raise LayoutError(f"{p}: not found")
    names = [r.name for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LayoutError(f"runs named twice: {', '.join(dup)} ({', '.join(str(r.root) for r in runs if r.name in dup)})")
    return runs


def _protocol_key(s: dict) -> dict:
    p = dict(s.get("protocol") or {})
    return {k: p.get(k) for k in ("name", "resolution", "spp", "sampler", "fov_deg", "camera_distance", "background",
                                   "albedo_samples", "chamfer_samples", "fscore_threshold")}


def comparability(summary: dict) -> tuple:
    """What makes two runs comparable beyond the protocol: the test-set manifest they were checked against
    (``benchmark.sha256``) and how their outputs were placed (``alignment.mode``: an aligned run is a protocol
    variant, "aligned to the ground truth")."""
    bench = summary.get("benchmark") if isinstance(summary.get("benchmark"), dict) else {}
    align = summary.get("alignment") if isinstance(summary.get("alignment"), dict) else {}
    return (bench.get("sha256"), align.get("mode") or "none")


def apart_reasons(runs: list[Run]) -> dict[str, str]:
    """{run: why it is shown but not ranked} for the runs whose manifest or alignment differs from the one most
    runs share (ties: the first run's)."""
    keys = [comparability(r.summary) for r in runs]
    ref = max(keys, key=lambda k: (keys.count(k), -keys.index(k))) if keys else None
    out = {}
    for r, k in zip(runs, keys):
        why = []
        if k[0] != ref[0]:
            why.append(f"test set {'manifest ' + k[0][:12] if k[0] else 'without a manifest'}, not the ranked runs' "
                       f"{'manifest ' + ref[0][:12] if ref[0] else '(no manifest)'}")
        if k[1] != ref[1]:
            why.append("aligned to the ground truth" if k[1] != "none" else "not aligned to the ground truth")
        if why:
            out[r.name] = "; ".join(why) + ": not ranked"
    return out


def build_table(runs: list[Run], table: str, rng: np.random.Generator, n_boot: int = 2000,
                common: set[str] | None = None) -> dict:
    """One table: per run the mean and CI of each metric on the common assets (and on its own), the best row per
    metric among the ranked runs (ties: every run at the best value), and each ranked row's paired test against the
    best. ``common``: the assets to rank on (default: those every run scored)."""
    if common is None:
        common = set.intersection(*(r.assets for r in runs)) if runs else set()
    common_sorted = sorted(common)
    apart = apart_reasons(runs)
    rows = []
    for r in runs:
        row = {"run": r.name, "upper_bound": r.upper_bound, "describe": r.describe(), "assets": len(r.assets),
               "missing_from_common": sorted(common - r.assets), "extra_assets": sorted(r.assets - common),
               "apart": apart.get(r.name), "aligned": comparability(r.summary)[1] != "none", "metrics": {}}
        for key, label, direction, dec in TABLES[table]:
            vals = r.values[table][key]
            on_common = [vals[a] for a in common_sorted if a in vals]
            own = list(vals.values())
            ci = bootstrap_ci(on_common, rng, n_boot)
            row["metrics"][key] = {"mean": float(np.mean(on_common)) if on_common else None,
                                   "ci95": list(ci) if on_common else None, "n": len(on_common),
                                   "mean_own_assets": float(np.mean(own)) if own else None, "n_own": len(own)}
        rows.append(row)
    ranked = [row for row in rows if not row["upper_bound"] and not row["apart"]]
    for key, label, direction, dec in TABLES[table]:
        cands = [row for row in ranked if row["metrics"][key]["mean"] is not None]
        if not cands:
            continue
        best_value = max(direction * row["metrics"][key]["mean"] for row in cands)
        scale = max(1.0, abs(best_value))
        best = [row for row in cands if abs(direction * row["metrics"][key]["mean"] - best_value) <= 1e-12 * scale]
        for row in rows:
            row["metrics"][key]["best"] = row in best
        ref = best[0]
        ref_run = next(r for r in runs if r.name == ref["run"])
        order = sorted(cands, key=lambda row: -direction * row["metrics"][key]["mean"])
        for rank, row in enumerate(order, start=1):
            row["metrics"][key]["rank"] = rank
        for row in rows:
            run = next(r for r in runs if r.name == row["run"])
            both = [a for a in common_sorted if a in run.values[table][key] and a in ref_run.values[table][key]]
            if row is ref or not both:
                row["metrics"][key]["vs_best"] = None
                continue
            t = paired_test([run.values[table][key][a] for a in both], [ref_run.values[table][key][a] for a in both],
                            rng, n_boot * 5)
            row["metrics"][key]["vs_best"] = {"against": ref["run"], **t}
    return {"table": table, "title": TABLE_TITLES[table], "common_assets": common_sorted, "rows": rows,
            "metrics": [{"key": k, "label": l, "direction": "higher is better" if d > 0 else "lower is better",
                         "decimals": dec} for k, l, d, dec in TABLES[table]]}


def build_leaderboard(runs: list[Run], seed: int = 0, n_boot: int = 2000) -> dict:
    """The whole report as one JSON-able dict (what every writer renders)."""
    if not runs:
        raise LayoutError("no runs to report")
    protocols = {json.dumps(_protocol_key(r.summary), sort_keys=True) for r in runs}
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x1EADB0]))
    main = [r for r in runs if not any(r.name == v for ab in ABLATIONS.values() for _, v in ab if v != "ours")]
    common = set.intersection(*(r.assets for r in runs))
    board = {
        "schema": "gceval-leaderboard/1", "gceval": __version__, "seed": seed, "bootstrap_resamples": n_boot,
        "protocol": runs[0].summary.get("protocol", {}), "protocols_agree": len(protocols) == 1,
        "protocol_differences": sorted(protocols) if len(protocols) > 1 else [],
        "toolkit": runs[0].summary.get("toolkit", {}),
        "runs": [{"name": r.name, "root": str(r.root), "assets": sorted(r.assets), "upper_bound": r.upper_bound,
                  "failed": r.summary.get("failed", {}), "protocol": _protocol_key(r.summary),
                  "inputs_sha256": {a: (v or {}).get("mesh_sha256") for a, v in
                                    ((r.summary.get("inputs") or {}).get("assets") or {}).items()},
                  "method": r.summary.get("method", {}).get("method"), "describe": r.describe()} for r in runs],
        "common_assets": sorted(common),
        "tables": {t: build_table(main, t, rng, n_boot) for t in TABLES},
        "ablations": {},
        "paper": PAPER,
    }
    by_name = {r.name: r for r in runs}
    for ab, variants in ABLATIONS.items():
        have = [(label, by_name[n]) for label, n in variants if n in by_name]
        if len(have) >= 2:
            t = build_table([r for _, r in have], "reconstruction", rng, n_boot)
            t["variants"] = {r.name: label for label, r in have}
            board["ablations"][ab] = t
    return board


# -- writers ----------------------------------------------------------------------------------------------------------
def _fmt(v, dec) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{dec}f}"


def _p(p) -> str:
    return "–" if p is None else ("<0.001" if p < 0.001 else f"{p:.3f}")


CONVENTIONS = ("LPIPS (AlexNet, v0.1), PSNR and SSIM on stored sRGB composited over the protocol's background; "
               "Chamfer: mean of the two mean point-to-mesh distances (normalised units, largest extent 1), F-score "
               "at the protocol's threshold; CVCS on the pixels the input view reaches")


def caption(board: dict) -> str:
    """The line every table and figure carries: protocol, metric conventions, toolkit version, what the means are."""
    p = board["protocol"]
    return (f"Protocol {p.get('name')} ({p.get('resolution')} px; ground truth {p.get('spp')} spp "
            f"{p.get('sampler', 'independent')}; over {p.get('background')}; Chamfer/F on {p.get('chamfer_samples')} "
            f"samples, F at {p.get('fscore_threshold')}). {CONVENTIONS}. gceval {board['gceval']}, gcdata "
            f"{board['toolkit'].get('gcdata', '?')}, Mitsuba {board['toolkit'].get('mitsuba', '?')}. Means over the "
            f"{len(board['common_assets'])} assets every run scored, [95% bootstrap CI] ({board['bootstrap_resamples']} "
            f"resamples, seed {board['seed']}).")


def markdown(board: dict, images: dict | None = None) -> str:
    out = ["# gceval leaderboard", "", caption(board), ""]
    if not board["protocols_agree"]:
        out += ["**Warning: the runs were made under different protocols; they are not comparable:**", ""]
        out += [f"- `{d}`" for d in board["protocol_differences"]] + [""]
    for t in board["tables"].values():
        out += _md_table(t, board)
    for name, t in board["ablations"].items():
        out += _md_table(t, board, title=f"Ablation: {name} (measured, reconstruction)")
    out += ["## Reported by the paper (on the authors' test set, not comparable with the rows above)", "",
            PAPER["source"], ""]
    for key in ("reconstruction", "nvs", "ablation_trajectory", "ablation_step", "ablation_pnvs"):
        rows = PAPER[key]
        cols = [c for c in ("lpips", "psnr", "ssim", "chamfer", "cvcs") if any(c in r for r in rows)]
        first = "method" if "method" in rows[0] else "variant"
        out += [f"**{key}**", "", "| " + first + " | " + " | ".join(c.upper() if c != "chamfer" else "Chamfer" for c in cols) + " |",
                "|---" * (len(cols) + 1) + "|"]
        out += ["| " + r[first] + " | " + " | ".join("–" if c not in r else str(r[c]) for c in cols) + " |" for r in rows]
        out.append("")
    if images:
        out += ["## Figures", "", caption(board), ""] + [f"![{k}]({v})" for k, v in images.items()] + [""]
    out += ["## Metric conventions (as the runs recorded them)", ""]
    out += [f"- **{k}**: {v}" for k, v in (board["protocol"].get("metric_conventions") or {}).items()] + [""]
    return "\n".join(out)


def _md_table(t: dict, board: dict, title: str | None = None) -> list[str]:
    mets = t["metrics"]
    out = [f"## {title or t['title']}", "",
           "| run | " + " | ".join(f"{m['label']} {'↑' if m['direction'].startswith('higher') else '↓'}" for m in mets)
           + " | assets |", "|---" * (len(mets) + 2) + "|"]
    for row in t["rows"]:
        cells = []
        for m in mets:
            v = row["metrics"][m["key"]]
            s = _fmt(v["mean"], m["decimals"])
            if v.get("best"):
                s = f"**{s}**"
            if v["ci95"]:
                s += f" [{_fmt(v['ci95'][0], m['decimals'])}, {_fmt(v['ci95'][1], m['decimals'])}]"
            vb = v.get("vs_best")
            if vb:
                s += f" p={_p(vb['p_permutation'])} (sign {_p(vb['p_sign'])})"
            cells.append(s)
        label = (t.get("variants") or {}).get(row["run"])
        name = (f"{label} ({row['run']})" if label else row["run"]) + \
            (" (upper bound: saw the ground truth; not ranked)" if row["upper_bound"] else "") + \
            (f" ({row['apart']})" if row.get("apart") else " (aligned to the ground truth)" if row.get("aligned")
             else "")
        flag = "" if not row["missing_from_common"] and not row["extra_assets"] else \
            f" ⚠ {len(row['extra_assets'])} assets outside the common set not used"
        out.append(f"| {name} | " + " | ".join(cells) + f" | {len(t['common_assets'])}{flag} |")
    out += ["", "Bold: best measured value (ties: all). p: paired permutation test (and sign test) of the "
                "per-asset differences against the best row. " + caption(board), ""]
    return out


def csv_text(board: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["table", "run", "upper_bound", "metric", "direction", "mean", "ci95_low", "ci95_high", "n_common",
                "mean_own_assets", "n_own", "best", "rank", "vs", "mean_difference", "p_permutation", "p_sign",
                "protocol", "gceval"])
    tables = list(board["tables"].items()) + [(f"ablation_{k}", v) for k, v in board["ablations"].items()]
    for name, t in tables:
        for row in t["rows"]:
            for m in t["metrics"]:
                v = row["metrics"][m["key"]]
                vb = v.get("vs_best") or {}
                w.writerow([name, row["run"], row["upper_bound"], m["key"], m["direction"], v["mean"],
                            *(v["ci95"] or [None, None]), v["n"], v["mean_own_assets"], v["n_own"], v.get("best"),
                            v.get("rank"), vb.get("against"), vb.get("mean_difference"), vb.get("p_permutation"),
                            vb.get("p_sign"), board["protocol"].get("name"), board["gceval"]])
    return buf.getvalue()


def _svg_lines(series: dict[str, list[tuple[float, float]]], title: str, ylabel: str, note: str) -> str:
    """A small line chart as inline SVG (hand-written: one chart kind, no plotting dependency, and the page stays
    one self-contained text file)."""
    W, H, L, R, T, B = 640, 300, 60, 150, 30, 40
    xs = [x for s in series.values() for x, _ in s]
    ys = [y for s in series.values() for _, y in s if y is not None and math.isfinite(y)]
    if not xs or not ys:
        return ""
    x0, x1 = min(xs), max(xs)
    y0, y1 = min(ys), max(ys)
    if y1 - y0 < 1e-9:
        y0, y1 = y0 - 1, y1 + 1
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad
    sx = lambda x: L + (x - x0) / max(x1 - x0, 1e-9) * (W - L - R)
    sy = lambda y: T + (1 - (y - y0) / (y1 - y0)) * (H - T - B)
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W} {H}" width="100%" role="img">',
             f'<text x="{L}" y="18" font-size="14">{html.escape(title)}</text>',
             f'<line x1="{L}" y1="{H - B}" x2="{W - R}" y2="{H - B}" stroke="#333"/>',
             f'<line x1="{L}" y1="{T}" x2="{L}" y2="{H - B}" stroke="#333"/>']
    for k in range(5):
        yv = y0 + k * (y1 - y0) / 4
        parts.append(f'<text x="{L - 6}" y="{sy(yv) + 4:.1f}" font-size="11" text-anchor="end">{yv:.3g}</text>')
        parts.append(f'<line x1="{L}" y1="{sy(yv):.1f}" x2="{W - R}" y2="{sy(yv):.1f}" stroke="#eee"/>')
    for xv in sorted(set(xs)):
        parts.append(f'<text x="{sx(xv):.1f}" y="{H - B + 16}" font-size="11" text-anchor="middle">{xv:g}°</text>')
    parts.append(f'<text x="{(L + W - R) / 2}" y="{H - 4}" font-size="11" text-anchor="middle">azimuth '
                 f'({html.escape(note)})</text>')
    parts.append(f'<text x="14" y="{(T + H - B) / 2}" font-size="11" transform="rotate(-90 14 {(T + H - B) / 2})" '
                 f'text-anchor="middle">{html.escape(ylabel)}</text>')
    for i, (name, pts) in enumerate(series.items()):
        c = colours[i % len(colours)]
        pts = [(x, y) for x, y in sorted(pts) if y is not None and math.isfinite(y)]
        parts.append('<polyline fill="none" stroke="{}" stroke-width="2" points="{}"/>'.format(
            c, " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in pts)))
        parts += [f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="3" fill="{c}"/>' for x, y in pts]
        parts.append(f'<text x="{W - R + 8}" y="{T + 14 + 16 * i}" font-size="12" fill="{c}">{html.escape(name)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def azimuth_series(runs: list[Run], table: str, metric: str, assets: list[str]) -> dict:
    """Per run: (azimuth, mean over ``assets`` of ``metric`` at the views of that azimuth) from the per-view values."""
    out = {}
    for r in runs:
        views = {v["name"]: v for v in (r.summary.get("protocol", {}).get("views", {}) or {}).get(
            "reconstruction" if table == "reconstruction" else "nvs", [])}
        acc: dict[float, list[float]] = {}
        for a in assets:
            per_view = ((r.summary["assets"].get(a) or {}).get(table) or {}).get("per_view") or {}
            for name, vals in per_view.items():
                az = views.get(name, {}).get("azimuth_deg")
                if az is None or vals.get(metric) is None:
                    continue
                acc.setdefault(((float(az) + 180) % 360) - 180, []).append(float(vals[metric]))
        if acc:
            out[r.name] = [(az, float(np.mean(v))) for az, v in sorted(acc.items())]
    return out


def _png_data_uri(image: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=6)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def method_strip(run: Run, gt_root: Path, asset: str) -> np.ndarray | None:
    """input | the method's novel views beside the ground truth's | its mesh rendered at two views (uint8 RGB)."""
    from gcdata.imageio import read_png
    from gcdata.layout.render import AssetDir

    from .evaluate import protocol_views
    from .results import RunDir
    from .sheet import TILE, _tile

    gt = AssetDir(Path(gt_root) / asset)
    if not gt.meta_path.is_file():
        return None
    inp, e12, e6 = protocol_views(gt)
    res = RunDir(run.root).asset(asset)
    n = run.summary["assets"][asset].get("nvs") or {}
    nvs_src = res.nvs_path if n.get("source") == "synthesized" else res.render_path

    def t(path: Path) -> np.ndarray:
        return np.asarray(_tile(read_png(path)))  # the run sheets' tile: composited over white, TILE px

    tiles = [t(gt.root / inp.files.rgb)]
    for v in e6[::2]:
        tiles += [t(nvs_src(v.name)) if nvs_src(v.name).is_file() else np.full((TILE, TILE, 3), 255, np.uint8),
                  t(gt.root / v.files.rgb)]
    for v in e12[3::6]:
        p = res.render_path(v.name)
        tiles.append(t(p) if p.is_file() else np.full((TILE, TILE, 3), 255, np.uint8))
    return np.concatenate(tiles, axis=1)


def write_reports(board: dict, runs: list[Run], out_dir: str | Path, gt_root: str | Path | None = None) -> dict:
    """leaderboard.json, leaderboard.csv, leaderboard.md and leaderboard.html (images embedded) in ``out_dir``, plus
    the figures as files beside them for the Markdown; returns {kind: path}."""
    from gcdata.imageio import ensure_dir, write_png, write_text_atomic

    out = ensure_dir(out_dir)
    figs = ensure_dir(out / "figures")
    common = board["common_assets"]
    gt_root = Path(gt_root) if gt_root else None
    if gt_root is None:
        gi = (runs[0].summary.get("inputs") or {}).get("ground_truth")
        gt_root = Path(gi) if gi else None
    strips, strip_files = [], {}
    if gt_root is not None and gt_root.is_dir() and common:
        for r in runs:
            s = method_strip(r, gt_root, common[0])
            if s is not None:
                write_png(figs / f"strip_{r.name}.png", s)
                strip_files[r.name] = f"figures/strip_{r.name}.png"
                strips.append((r.name, s))
    plots = {}
    main_runs = [r for r in runs if any(row["run"] == r.name for row in board["tables"]["reconstruction"]["rows"])]
    for metric, label in (("psnr", "PSNR (dB)"), ("ssim", "SSIM"), ("lpips", "LPIPS")):
        svg = _svg_lines(azimuth_series(main_runs, "reconstruction", metric, common),
                         f"Reconstruction {label} against azimuth (mean over {len(common)} assets)", label,
                         "0° = the input view; loop closure shows at ±180°")
        if svg:
            (figs / f"azimuth_{metric}.svg").write_text(svg)
            plots[metric] = svg
    paths = {"json": out / "leaderboard.json", "csv": out / "leaderboard.csv", "md": out / "leaderboard.md",
             "html": out / "leaderboard.html"}
    write_text_atomic(paths["json"], json.dumps(board, indent=1, default=float))
    write_text_atomic(paths["csv"], csv_text(board))
    md_images = {**{f"{k}: input, novel views beside the ground truth, mesh": v for k, v in strip_files.items()},
                 **{f"{k} against azimuth": f"figures/azimuth_{k}.svg" for k in plots}}
    write_text_atomic(paths["md"], markdown(board, md_images))
    write_text_atomic(paths["html"], html_page(board, runs, strips, plots, gt_root))
    return paths


CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1180px;
padding:16px 20px;color:#222;line-height:1.4}h1{font-size:1.6em;margin:.2em 0}h2{font-size:1.2em;margin-top:1.6em;
border-bottom:1px solid #ddd}table{border-collapse:collapse;width:100%;font-size:.9em;margin:.5em 0}
th,td{border-bottom:1px solid #e5e5e5;padding:4px 6px;text-align:right;white-space:nowrap}th:first-child,
td:first-child{text-align:left;white-space:normal}td.best{font-weight:700;background:#eef7ee}.ci{color:#777;
font-size:.85em}.p{color:#555;font-size:.85em}.cap{color:#555;font-size:.82em;margin:.2em 0 1em}.ub{color:#8a5a00}
.warn{background:#fff4e5;border:1px solid #f0c36d;padding:6px 10px}.paper{background:#f6f6fa}.wrap{overflow-x:auto}
img.strip{max-width:100%;height:auto;border:1px solid #eee}svg{max-width:760px}.thumb{width:64px;height:64px}"""


def _html_table(t: dict, board: dict, title: str | None = None, variants: dict | None = None) -> str:
    mets = t["metrics"]
    h = [f"<h2>{html.escape(title or t['title'])}</h2><div class='wrap'><table><tr><th>run</th>"]
    h += [f"<th>{m['label']} {'↑' if m['direction'].startswith('higher') else '↓'}</th>" for m in mets]
    h.append("<th>assets</th></tr>")
    for row in t["rows"]:
        label = html.escape((variants or {}).get(row["run"], row["run"]))
        sub = html.escape(row["describe"])
        if row["upper_bound"]:
            label += " <span class='ub'>(upper bound: saw the ground truth; not ranked)</span>"
        if row.get("apart") or row.get("aligned"):
            label += f" <span class='ub'>({html.escape(row.get('apart') or 'aligned to the ground truth')})</span>"
        h.append(f"<tr><td>{label}<div class='ci'>{sub}</div></td>")
        for m in mets:
            v = row["metrics"][m["key"]]
            cls = " class='best'" if v.get("best") else ""
            ci = f"<div class='ci'>[{_fmt(v['ci95'][0], m['decimals'])}, {_fmt(v['ci95'][1], m['decimals'])}]</div>" \
                if v["ci95"] else ""
            vb = v.get("vs_best")
            p = f"<div class='p'>p={_p(vb['p_permutation'])} (sign {_p(vb['p_sign'])})</div>" if vb else ""
            h.append(f"<td{cls}>{_fmt(v['mean'], m['decimals'])}{ci}{p}</td>")
        flag = ""
        if row["extra_assets"] or row["missing_from_common"]:
            flag = f"<div class='p'>⚠ {len(row['extra_assets'])} of its {row['assets']} assets outside the common set</div>"
        h.append(f"<td>{len(t['common_assets'])}{flag}</td></tr>")
    h.append(f"</table></div><p class='cap'>Bold: best measured value (ties: all). p: paired permutation test (and "
             f"sign test) of the per-asset differences against the best row. {html.escape(caption(board))}</p>")
    return "".join(h)


def html_page(board: dict, runs: list[Run], strips: list, plots: dict, gt_root: Path | None) -> str:
    """One self-contained page: the tables, the paper's block, the figures (PNG as data URIs, SVG inline)."""
    h = ["<!doctype html><html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
         "content='width=device-width, initial-scale=1'><title>gceval leaderboard</title>"
         f"<style>{CSS}</style></head><body><h1>gceval leaderboard</h1><p class='cap'>{html.escape(caption(board))}</p>"]
    if not board["protocols_agree"]:
        h.append("<p class='warn'>The runs were made under different protocols and are not comparable: " +
                 "; ".join(html.escape(d) for d in board["protocol_differences"]) + "</p>")
    flagged = [r for r in board["runs"] if set(r["assets"]) != set(board["common_assets"])]
    if flagged:
        h.append("<p class='warn'>Ranked on the " + str(len(board["common_assets"])) + " assets every run scored; " +
                 "; ".join(f"{html.escape(r['name'])} also has {len(set(r['assets']) - set(board['common_assets']))}"
                           f" other assets (not used)" for r in flagged) + ".</p>")
    for t in board["tables"].values():
        h.append(_html_table(t, board))
    for name, t in board["ablations"].items():
        h.append(_html_table(t, board, f"Ablation: {name} (measured; reconstruction)", t.get("variants")))
    h.append("<div class='paper'><h2>Reported by the paper — on the authors' test set, not comparable with the rows "
             f"above</h2><p class='cap'>{html.escape(PAPER['source'])}</p>")
    for key in ("reconstruction", "nvs", "ablation_trajectory", "ablation_step", "ablation_pnvs"):
        rows = PAPER[key]
        first = "method" if "method" in rows[0] else "variant"
        cols = [c for c in ("lpips", "psnr", "ssim", "chamfer", "cvcs") if any(c in r for r in rows)]
        h.append(f"<div class='wrap'><table><tr><th>{html.escape(key)}</th>" +
                 "".join(f"<th>{c.upper() if c != 'chamfer' else 'Chamfer'}</th>" for c in cols) + "</tr>")
        for r in rows:
            h.append(f"<tr><td>{html.escape(r[first])}</td>" +
                     "".join(f"<td>{'–' if c not in r else r[c]}</td>" for c in cols) + "</tr>")
        h.append("</table></div>")
    h.append("</div>")
    if strips:
        common = board["common_assets"]
        h.append(f"<h2>What the methods made ({html.escape(common[0])})</h2><p class='cap'>Per run: the input view; "
                 "three novel views (eval6 at azimuth 0°, 120°, −120°, elevation 20°), each beside the ground truth; "
                 "its mesh rendered unlit at two reconstruction views. " + html.escape(caption(board)) + "</p>")
        for name, s in strips:
            h.append(f"<p><b>{html.escape(name)}</b><br><img class='strip' alt='{html.escape(name)}' "
                     f"src='{_png_data_uri(s)}'></p>")
    for metric, svg in plots.items():
        h.append(f"<h2>Reconstruction {metric.upper()} against azimuth</h2>{svg}<p class='cap'>"
                 f"{html.escape(caption(board))}</p>")
    h.append(_asset_table(board, runs, gt_root))
    h.append("<h2>Metric conventions (as the runs recorded them)</h2><ul>" + "".join(
        f"<li><b>{html.escape(k)}</b>: {html.escape(str(v))}</li>"
        for k, v in (board["protocol"].get("metric_conventions") or {}).items()) + "</ul>")
    h.append(f"<p class='cap'>Written by gceval {board['gceval']} (`gceval leaderboard`); runs: " +
             ", ".join(f"{html.escape(r['name'])} ({html.escape(r['root'])})" for r in board["runs"]) + "</p>")
    h.append("</body></html>")
    return "".join(h)


def _asset_table(board: dict, runs: list[Run], gt_root: Path | None) -> str:
    """Per asset: a thumbnail of its input view and each run's reconstruction PSNR / Chamfer."""
    from gcdata.imageio import read_png
    from gcdata.layout.render import AssetDir

    from .evaluate import protocol_views
    from .sheet import _tile

    assets = sorted(set().union(*(r.assets for r in runs)))
    h = ["<h2>Per asset (reconstruction PSNR / Chamfer)</h2><div class='wrap'><table><tr><th>asset</th><th></th>"]
    h += [f"<th>{html.escape(r.name)}</th>" for r in runs]
    h.append("</tr>")
    for a in assets:
        thumb = ""
        if gt_root is not None and (Path(gt_root) / a / "meta.json").is_file():
            inp = protocol_views(AssetDir(Path(gt_root) / a))[0]
            im = _tile(read_png(Path(gt_root) / a / inp.files.rgb))
            im.thumbnail((64, 64))
            thumb = f"<img class='thumb' alt='{html.escape(a)}' src='{_png_data_uri(np.asarray(im))}'>"
        mark = "" if a in board["common_assets"] else " <span class='p'>(not in every run)</span>"
        h.append(f"<tr><td>{html.escape(a)}{mark}</td><td>{thumb}</td>")
        for r in runs:
            p = r.values["reconstruction"]["psnr"].get(a)
            c = r.values["reconstruction"]["chamfer"].get(a)
            h.append(f"<td>{_fmt(p, 2)} / {_fmt(c, 4)}</td>" if p is not None or c is not None else "<td>–</td>")
        h.append("</tr>")
    h.append(f"</table></div><p class='cap'>{html.escape(caption(board))}</p>")
    return "".join(h)


def leaderboard(paths: list[str | Path], out_dir: str | Path, seed: int = 0, n_boot: int = 2000,
                gt_root: str | Path | None = None) -> dict:
    """Read the runs under ``paths`` and write the reports into ``out_dir``; returns {kind: path}."""
    runs = find_runs(paths)
    board = build_leaderboard(runs, seed, n_boot)
    return write_reports(board, runs, out_dir, gt_root)
