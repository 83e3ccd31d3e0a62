"""What a batch command reports: which assets it did, skipped (already complete) and failed (with the reason)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


@dataclass
class BatchSummary:
    out_dir: Path
    verb: str = "done"  # how the summary line names finished assets ("rendered", "simulated")
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    results: dict[str, dict] = field(default_factory=dict)  # per asset, for done and skipped assets
    seconds: float = 0.0
    detail: Callable[[str, dict], str | None] | None = None  # one line per asset result, if given

    @property
    def ok(self) -> bool:
        return not self.failed

    def text(self) -> str:
        lines = [f"{len(self.done)} {self.verb}, {len(self.skipped)} already complete (skipped), "
                 f"{len(self.failed)} failed, in {self.seconds:.1f} s -> {self.out_dir}"]
        if self.detail is not None:
            lines += [f"  {aid}: {d}" for aid, r in self.results.items() if (d := self.detail(aid, r))]
        lines += [f"  FAILED {aid}: {reason}" for aid, reason in self.failed.items()]
        return "\n".join(lines)
