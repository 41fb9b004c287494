"""Where the benchmark reads scenes and writes its report."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "studies" / "scenes"
