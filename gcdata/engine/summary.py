"""What a batch reports: which jobs it did, skipped (already complete) and failed (with the reason), and the
warnings of the ones it did."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


@dataclass
class BatchSummary:
    out_dir: Path
    verb: str = "done"  # how the summary line names finished jobs ("rendered", "simulated")
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    warnings: dict[str, list[str]] = field(default_factory=dict)
    results: dict[str, dict] = field(default_factory=dict)  # per job, for done and skipped jobs
    seconds: float = 0.0
    detail: Callable[[str, dict], str | None] | None = None  # one line per result, if given
    engine: dict | None = None  # what a non-local engine ran on (the Ray version, address, CPUs)

    @property
    def ok(self) -> bool:
        return not self.failed

    def text(self) -> str:
        n_warn = sum(len(w) for w in self.warnings.values())
        lines = [f"{len(self.done)} {self.verb}, {len(self.skipped)} already complete (skipped), "
                 f"{len(self.failed)} failed" + (f", {n_warn} warnings" if n_warn else "")
                 + f", in {self.seconds:.1f} s -> {self.out_dir}"]
        if self.detail is not None:
            lines += [f"  {k}: {d}" for k, r in self.results.items() if (d := self.detail(k, r))]
        lines += [f"  WARNING {k}: {w}" for k, ws in self.warnings.items() for w in ws]
        lines += [f"  FAILED {k}: {reason}" for k, reason in self.failed.items()]
        return "\n".join(lines)
