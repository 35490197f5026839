"""What every report section is written from and into: the results folder it reads and the report's folder."""

import json
from pathlib import Path

import pandas as pd


class ReportContext:
    """The folders a report is written from and into; every section reads its tables through it."""

    def __init__(self, results_dir: Path, paper_dir: Path):
        self.results_dir, self.paper_dir = Path(results_dir), Path(paper_dir)

    def csv(self, name: str) -> pd.DataFrame:
        return pd.read_csv(self.results_dir / name)

    def link(self, name: str) -> str:
        """A link to a figure (written beside the report) or to a file of the results folder, as the repository
        lays them out (paper/ beside results/): the same text wherever the report is written."""
        return name if name.endswith(".svg") else f"../{self.results_dir.resolve().name}/{name}"

    def provenance(self, name: str) -> dict | None:
        path = self.results_dir / f"{name}.provenance.json"
        return json.loads(path.read_text()) if path.is_file() else None
