"""A campaign's results folder: one Parquet part per batch, written whole or not at all.

``DIR/campaign.json`` names the campaign (its file's canonical content and
the machine, :meth:`CampaignSpec.digest`); ``DIR/runs/part-NNNNN.parquet``
holds batch NNNNN, written to a temporary name and renamed, so an
interrupted campaign leaves only whole parts and a rerun computes the
missing batches only. A folder of another campaign is refused.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from .spec import CampaignError, CampaignSpec

INSTALL_HINT = "pip install -e '.[campaign]' (pyarrow, dask[distributed])"


def pyarrow_modules():
    """(pyarrow, pyarrow.parquet), or CampaignError saying what to install."""
    try:
        import pyarrow
        import pyarrow.parquet as parquet
    except ImportError:
        raise CampaignError(f"campaigns stream their results to Parquet: {INSTALL_HINT}") from None
    return pyarrow, parquet


class ResultStore:
    """The results folder ``out`` of ``spec`` on ``machine``."""

    def __init__(self, out: Path, spec: CampaignSpec, machine: str):
        self.out, self.spec, self.machine = Path(out), spec, machine
        self.runs_dir = self.out / "runs"
        self.digest = spec.digest(machine)

    def open(self) -> None:
        """Create the folder, or check that it holds this campaign."""
        marker = self.out / "campaign.json"
        if marker.is_file():
            recorded = json.loads(marker.read_text(encoding="utf-8"))
            if recorded.get("digest") != self.digest:
                raise CampaignError(f"{self.out}: holds the results of another campaign "
                                    f"({recorded.get('source')}, machine "
                                    f"{recorded.get('machine')}); use another --out")
        else:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            text = json.dumps({"digest": self.digest, "source": self.spec.source,
                               "machine": self.machine, "campaign": self.spec.canonical()},
                              indent=2)
            temporary = marker.with_suffix(".json.tmp")
            temporary.write_text(text + "\n", encoding="utf-8")
            os.replace(temporary, marker)
        self.runs_dir.mkdir(parents=True, exist_ok=True)

    def part(self, batch: int) -> Path:
        return self.runs_dir / f"part-{batch:05d}.parquet"

    def done(self) -> set[int]:
        """The batches already on disk."""
        return {int(p.stem.split("-")[1]) for p in self.runs_dir.glob("part-*.parquet")}

    def pending(self) -> list[int]:
        done = self.done()
        return [b for b in range(self.spec.batches) if b not in done]

    def write(self, batch: int, rows: list[dict]) -> None:
        """Batch ``batch``'s rows as one part (atomically)."""
        pyarrow, parquet = pyarrow_modules()
        table = pyarrow.Table.from_pylist(rows)
        temporary = self.runs_dir / f".part-{batch:05d}.parquet.tmp"
        parquet.write_table(table, temporary)
        os.replace(temporary, self.part(batch))

    def read(self):
        """Every part as one pyarrow Table, in run order."""
        pyarrow, parquet = pyarrow_modules()
        parts = sorted(self.runs_dir.glob("part-*.parquet"))
        if not parts:
            raise CampaignError(f"{self.out}: no results yet")
        table = pyarrow.concat_tables([parquet.read_table(p) for p in parts])
        return table.sort_by("run_id")
