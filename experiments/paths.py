"""Where the committed results, the report and the configs live in a checkout (importing nothing heavy)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "results"
PAPER_DIR = ROOT / "paper"
CONFIG_DIR = Path(__file__).parent / "configs"
