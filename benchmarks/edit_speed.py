"""What an edit costs: its extra time (G' renders, edit-region ray casts, its loop, its files) per asset, as a ratio to
rendering the asset -- goal below 1 -- and the overview sheet of the edits (``--sheet``, e.g. docs/edits.png).

Each asset is rendered once (render defaults: 512 px, 16 spp multijitter, sky, 10 views), then simulated in
alternating rounds with ``--task recon`` and ``--task recon,edit`` (``--edits`` edits), both without the
coverage/Chamfer reports (a measurement, run once untimed for the figures and the sheet); an edit's cost is the
difference divided by the number of edits. One process, the same machine, so the ratio is what counts.

    python benchmarks/edit_speed.py [ASSET ...] [--edits 2] [--rounds 2] [--sheet docs/edits.png]

Default assets: three shared outfits (the embedded samples without ../shared). Writes
benchmarks/results/edit_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
SHARED = ROOT / ".." / "shared" / "assets" / "garments"
DEFAULT = ("female_casualsuit01", "male_casualsuit01", "male_worksuit01")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assets", nargs="*", type=Path)
    ap.add_argument("--edits", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--sheet", type=Path, default=None, help="write the overview of the edits here")
    args = ap.parse_args()
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    work = Path(tempfile.mkdtemp(prefix="gc_edit_"))
    try:
        assets = list(args.assets) or [SHARED / a for a in DEFAULT if (SHARED / a).is_dir()]
        if not assets:
            from gcdata.samples import write_samples

            assets = [p.parent for p in write_samples(work / "samples", names=["tshirt", "trousers", "skirt"])]
            print("../shared/assets missing: the embedded samples", file=sys.stderr)
        s = render_dataset(assets, work / "render", load_render_config(None, {"resolution": args.resolution}),
                           show_progress=False)
        assert s.ok, s.text()
        render_s = {aid: r["timings"]["total_s"] for aid, r in s.results.items()}
        recon = load_simulate_config(None, {"task": "recon", "report_samples": 0})
        joint = load_simulate_config(None, {"task": "recon,edit", "edits": args.edits, "report_samples": 0})
        times = {aid: {"recon": [], "joint": []} for aid in render_s}
        for r in range(args.rounds):
            for name, cfg in (("recon", recon), ("joint", joint)):
                out = work / f"pairs_{name}_{r}"
                sim = simulate_dataset(work / "render", out, cfg, show_progress=False)
                assert sim.ok, sim.text()
                for aid, res in sim.results.items():
                    times[aid][name].append(res["seconds"])
        # the coverage/Chamfer reports are a measurement, not part of making the pairs: one untimed run with them
        last = work / "pairs_reported"
        rep = load_simulate_config(None, {"task": "recon,edit", "edits": args.edits, "report_samples": 20000})
        sim = simulate_dataset(work / "render", last, rep, show_progress=False)
        assert sim.ok, sim.text()
        rows = {}
        print(f"{'asset':<24}{'render s':>9}{'recon s':>9}{'+edits s':>10}{'per edit s':>11}{'edit/render':>12}"
              f"{'covered':>9}{'chamfer':>9}")
        for aid in sorted(render_s):
            t_recon, t_joint = float(np.median(times[aid]["recon"])), float(np.median(times[aid]["joint"]))
            per_edit = (t_joint - t_recon) / args.edits
            meta = json.loads((last / aid / "meta.json").read_text())
            cov = [e["report"]["removed_seen_covered"] for e in meta["edits"]]
            cham = [e["report"]["chamfer_edited_plus_cloud"] for e in meta["edits"]]
            rows[aid] = {"render_s": render_s[aid], "recon_s": t_recon, "joint_s": t_joint, "per_edit_s": per_edit,
                         "ratio": per_edit / render_s[aid], "covered": cov, "chamfer": cham}
            print(f"{aid:<24}{render_s[aid]:>9.2f}{t_recon:>9.2f}{t_joint - t_recon:>10.2f}{per_edit:>11.2f}"
                  f"{per_edit / render_s[aid]:>12.2f}{min(cov):>9.4f}{max(cham):>9.5f}")
        if args.sheet:
            from gcdata.preview import edits_overview

            print("sheet:", edits_overview([last / aid for aid in sorted(render_s)], args.sheet))
        res = HERE / "results"
        res.mkdir(exist_ok=True)
        (res / "edit_speed.json").write_text(json.dumps({"cpu_count": os.cpu_count(), "edits": args.edits,
                                                         "resolution": args.resolution, "assets": rows}, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
