"""The leaderboard's statistics: means with bootstrap confidence intervals over assets, ranks on the common subset,
paired tests against the best row, and the per-azimuth series with their bands.

What a reader can trust:

* rows are ranked on the assets every compared run scored (the common subset); a run that covers fewer or other
  assets is flagged with what it lacks, never silently compared on its own set;
* each mean has a 95% percentile-bootstrap confidence interval over assets (seeded, ``n_boot`` resamples);
* every row is compared with the best row by the per-asset differences: a paired permutation test of the mean
  difference (two-sided, exact for small sets; scipy) and a sign test (exact binomial), so a gap that is noise shows
  as one;
* a run that saw the ground truth (``uses_ground_truth``: the oracle) is marked as an upper bound and not ranked;
* a run with non-finite values (NaN, infinity) on common assets gets no mean for that metric and is not ranked on it:
  the values are listed, never dropped;
* rows are ordered by their mean rank over the table's metrics (upper bounds last).
"""
from __future__ import annotations

import json
import math
from typing import cast

import numpy as np

from gcdata.errors import LayoutError

from .. import __version__
from .metrics import ABLATIONS, TABLE_TITLES, TABLES, table_title
from .paper import paper_numbers
from .runs import Run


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


def _protocol_key(s: dict) -> dict:
    p = dict(s.get("protocol") or {})
    return {k: p.get(k) for k in ("name", "resolution", "spp", "sampler", "fov_deg", "camera_distance", "background",
                                   "albedo_samples", "chamfer_samples", "fscore_threshold")}


def comparability(summary: dict) -> tuple:
    """What makes two runs comparable beyond the protocol: the test-set manifest they were checked against
    (``benchmark.sha256``) and how their outputs were placed (``alignment.mode``: an aligned run is a protocol
    variant, "aligned to the ground truth")."""
    bench = cast(dict, summary.get("benchmark")) if isinstance(summary.get("benchmark"), dict) else {}
    align = cast(dict, summary.get("alignment")) if isinstance(summary.get("alignment"), dict) else {}
    return (bench.get("sha256"), align.get("mode") or "none")


def apart_reasons(runs: list[Run]) -> dict[str, str]:
    """{run: why it is shown but not ranked} for the runs whose manifest or alignment differs from the one most
    runs share (ties: the first run's)."""
    keys = [comparability(r.summary) for r in runs]
    ref = cast(tuple, max(keys, key=lambda k: (keys.count(k), -keys.index(k))) if keys else None)  # None: no runs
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


def _order_rows(rows: list[dict], keys: list[str]) -> list[dict]:
    """Ranked rows by their mean rank over the metrics (``keys``) they were ranked on (ties: the first metric's rank,
    then the name), then the rows without ranks (upper bounds, runs with no values); each ranked row gets ``rank``."""

    def mean_rank(row):
        r = [row["metrics"][k]["rank"] for k in keys if row["metrics"][k].get("rank") is not None]
        return sum(r) / len(r) if r else None

    ranked = [row for row in rows if not row["upper_bound"] and not row.get("apart") and mean_rank(row) is not None]
    rest = [row for row in rows if row not in ranked]
    ranked.sort(key=lambda row: (mean_rank(row), row["metrics"][keys[0]].get("rank") or 1e9, row["run"]))
    for i, row in enumerate(ranked, start=1):
        row["rank"], row["mean_rank"] = i, mean_rank(row)
    for row in rest:
        row["rank"], row["mean_rank"] = None, None
    return ranked + rest


def build_table(runs: list[Run], table: str, rng: np.random.Generator, n_boot: int = 2000,
                common: set[str] | None = None) -> dict:
    """One table: per run the mean and CI of each metric on the common assets (and on its own), the best and second
    row per metric among the ranked runs (ties: every run at that value), and each ranked row's paired test against
    the best. ``common``: the assets to rank on (default: those every run scored). Rows come ordered by rank."""
    from ..protocol import protocol_of_summary

    if common is None:
        common = set.intersection(*(r.assets for r in runs)) if runs else set()
    common_sorted = sorted(common)
    apart = apart_reasons(runs)
    # the metrics the runs' protocol gives this table (the first run's; runs under other protocols are set apart)
    chosen = protocol_of_summary(runs[0].summary).table_keys(table) if runs else tuple(m.key for m in TABLES[table])
    mets = [m for m in TABLES[table] if m.key in chosen]
    rows = []
    for r in runs:
        row = {"run": r.name, "upper_bound": r.upper_bound, "describe": r.describe(), "assets": len(r.assets),
               "missing_from_common": sorted(common - r.assets), "extra_assets": sorted(r.assets - common),
               "apart": apart.get(r.name), "aligned": comparability(r.summary)[1] != "none", "metrics": {}}
        for key, label, direction, dec in mets:
            vals = r.values[table][key]
            bad = {a: v for a, v in (r.nonfinite.get(table, {}).get(key) or {}).items() if a in common}
            on_common = [vals[a] for a in common_sorted if a in vals]
            own = list(vals.values())
            ok = bool(on_common) and not bad
            ci = bootstrap_ci(on_common, rng, n_boot) if ok else None
            row["metrics"][key] = {"mean": float(np.mean(on_common)) if ok else None,
                                   "ci95": list(cast(tuple, ci)) if ok else None, "n": len(on_common),
                                   "mean_own_assets": float(np.mean(own)) if own else None, "n_own": len(own),
                                   "nonfinite": dict(sorted(bad.items()))}
        rows.append(row)
    ranked = [row for row in rows if not row["upper_bound"] and not row["apart"]]
    for key, label, direction, dec in mets:
        for row in rows:
            row["metrics"][key].update(best=False, second=False)
        cands = [row for row in ranked if row["metrics"][key]["mean"] is not None]
        if not cands:
            continue
        levels = sorted({direction * row["metrics"][key]["mean"] for row in cands}, reverse=True)
        scale = max(1.0, abs(levels[0]))
        at = lambda row, lv: abs(direction * row["metrics"][key]["mean"] - lv) <= 1e-12 * scale
        best = [row for row in cands if at(row, levels[0])]
        for row in best:
            row["metrics"][key]["best"] = True
        if len(levels) > 1:
            for row in cands:
                if at(row, levels[1]) and not row["metrics"][key]["best"]:
                    row["metrics"][key]["second"] = True
        ref = best[0]
        ref_run = next(r for r in runs if r.name == ref["run"])
        order = sorted(cands, key=lambda row: -direction * row["metrics"][key]["mean"])
        for rank, row in enumerate(order, start=1):
            row["metrics"][key]["rank"] = rank
        for row in rows:
            run = next(r for r in runs if r.name == row["run"])
            both = [a for a in common_sorted if a in run.values[table][key] and a in ref_run.values[table][key]]
            if row is ref or not both or row["metrics"][key]["nonfinite"]:
                row["metrics"][key]["vs_best"] = None
                continue
            t = paired_test([run.values[table][key][a] for a in both], [ref_run.values[table][key][a] for a in both],
                            rng, n_boot * 5)
            row["metrics"][key]["vs_best"] = {"against": ref["run"], **t}
    title = table_title(table, protocol_of_summary(runs[0].summary)) if runs else TABLE_TITLES[table]
    return {"table": table, "title": title, "common_assets": common_sorted,
            "rows": _order_rows(rows, [m.key for m in mets]),
            "metrics": [{"key": k, "label": l, "direction": "higher is better" if d > 0 else "lower is better",
                         "decimals": dec} for k, l, d, dec in mets]}


def azimuth_series(runs: list[Run], table: str, metric: str, assets: list[str], rng: np.random.Generator | None = None,
                   n_boot: int = 2000) -> dict:
    """Per run: [(azimuth in [-180, 180), mean over ``assets`` of ``metric`` at that azimuth, CI low, CI high)],
    from the per-view values (an asset's views at one azimuth averaged first; the CI is the bootstrap over assets)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    out = {}
    for r in runs:
        views = {v["name"]: v for v in (r.summary.get("protocol", {}).get("views", {}) or {}).get(
            "reconstruction" if table == "reconstruction" else "nvs", [])}
        acc: dict[float, dict[str, list[float]]] = {}
        for a in assets:
            per_view = ((r.summary["assets"].get(a) or {}).get(table) or {}).get("per_view") or {}
            for name, vals in per_view.items():
                az = views.get(name, {}).get("azimuth_deg")
                v = vals.get(metric)
                if az is None or v is None or not math.isfinite(v):
                    continue
                acc.setdefault(((float(az) + 180) % 360) - 180, {}).setdefault(a, []).append(float(v))
        if acc:
            pts = []
            for az, per_asset in sorted(acc.items()):
                means = [float(np.mean(v)) for v in per_asset.values()]
                lo, hi = bootstrap_ci(means, rng, n_boot)
                pts.append((az, float(np.mean(means)), lo, hi))
            out[r.name] = pts
    return out


def build_leaderboard(runs: list[Run], seed: int = 0, n_boot: int = 2000) -> dict:
    """The whole report as one JSON-able dict (what every writer renders)."""
    if not runs:
        raise LayoutError("no runs to report")
    protocols = {json.dumps(_protocol_key(r.summary), sort_keys=True) for r in runs}
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x1EADB0]))
    ablations, variants = ablation_groups(runs)
    main = [r for r in runs if id(r) not in variants]  # an ablation's variants: not main rows
    common = set.intersection(*(r.assets for r in runs))
    nonfinite = [f"{r.name}: {t} {k} is {v} on {a}" for r in runs for t, ks in r.nonfinite.items()
                 for k, per in ks.items() for a, v in sorted(per.items())]
    board = {
        "schema": "gceval-leaderboard/1", "gceval": __version__, "seed": seed, "bootstrap_resamples": n_boot,
        "protocol": runs[0].summary.get("protocol", {}), "protocols_agree": len(protocols) == 1,
        "protocol_differences": sorted(protocols) if len(protocols) > 1 else [],
        "toolkit": runs[0].summary.get("toolkit", {}),
        "runs": [{"name": r.name, "root": str(r.root), "assets": sorted(r.assets), "upper_bound": r.upper_bound,
                  "failed": r.summary.get("failed", {}), "protocol": _protocol_key(r.summary),
                  "inputs_sha256": {a: (v or {}).get("mesh_sha256") if isinstance(v, dict) else None for a, v in
                                    ((r.summary.get("inputs") or {}).get("assets") or {}).items()},
                  "method": r.summary.get("method", {}).get("method"), "describe": r.describe()} for r in runs],
        "common_assets": sorted(common),
        "nonfinite_values": nonfinite,
        "tables": {t: build_table(main, t, rng, n_boot) for t in TABLES},
        "ablations": {},
        "paper": paper_numbers(),
    }
    for ab, group in ablations.items():
        t = build_table([r for _, r, _ in group], "reconstruction", rng, n_boot)
        t["variants"] = {r.name: label for label, r, _ in group}
        t["option"] = ABLATIONS[ab].option
        board["ablations"][ab] = t
    return board


def _option_label(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def ablation_groups(runs: list[Run]) -> tuple[dict[str, list[tuple[str, Run, bool]]], set[int]]:
    """Per ablation of :data:`ABLATIONS`: (label, run, holds the default value) of the runs of its method whose
    recorded options are alike but for its option (and whose outputs were placed alike), in the option's order --
    the group with the default value and the most distinct values, where there are several; none with fewer than
    two values. Also the ids of every variant run (in any such group, away from the default value): the report
    shows them in the ablation tables, not as main rows."""
    from gcdata.config import to_dict

    from ..config import MethodOptions

    defaults = to_dict(MethodOptions())
    out, variants = {}, set()
    for name, ab in ABLATIONS.items():
        groups: dict[str, dict] = {}
        for r in sorted(runs, key=lambda r: r.name):
            m = r.summary.get("method") or {}
            opts = m.get("options")
            if m.get("method") != ab.method or not isinstance(opts, dict) or ab.option not in opts:
                continue
            rest = json.dumps([{k: v for k, v in opts.items() if k != ab.option},
                               (r.summary.get("alignment") or {}).get("mode")], sort_keys=True, default=str)
            groups.setdefault(rest, {}).setdefault(json.dumps(opts[ab.option]), (opts[ab.option], r))
        candidates = [g for g in groups.values() if len(g) >= 2]
        default = defaults.get(ab.option)
        variants |= {id(r) for g in candidates for v, r in g.values() if v != default}
        if not candidates:
            continue
        best = max(candidates, key=lambda g: (any(v == default for v, _ in g.values()), len(g)))
        ordered = sorted(best.values(), key=lambda vr: (not isinstance(vr[0], (int, float)), vr[0]
                                                        if isinstance(vr[0], (int, float)) else str(vr[0])))
        out[name] = [(_option_label(v), r, v == default) for v, r in ordered]
    return out, variants


def strict_json(board: dict) -> str:
    """leaderboard.json: strict JSON (``allow_nan=False``); a non-finite float becomes null (the report lists such
    values by name in ``nonfinite_values``)."""

    def clean(x):
        if isinstance(x, float):
            return x if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, np.generic):
            return clean(x.item())
        return x

    return json.dumps(clean(board), indent=1, allow_nan=False, ensure_ascii=False)
