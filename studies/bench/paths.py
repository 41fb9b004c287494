"""Where the benchmark reads scenes and writes its report, and which code it measures."""
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "studies" / "scenes"


def code_version() -> str:
    """The checkout's `git describe --always --dirty` ("unknown" outside a git checkout)."""
    git = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True, cwd=ROOT)
    return git.stdout.strip() or "unknown"
