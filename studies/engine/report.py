"""Report writers: tables (CSV + Markdown), time-history figures, per-study README and the index.

Every file is written atomically (a temporary file beside it, then a rename): an interrupted or
concurrent run leaves the old file or the new one, never a part that looks complete."""
from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path
from typing import Iterable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from particle.core.output import atomic_write_bytes, atomic_write_text  # noqa: E402

REF_STYLES = {"Euler-Bernoulli": dict(color="0.55", ls="--", lw=1.2), "Timoshenko": dict(color="k", ls=":", lw=1.6),
              "FEM": dict(color="k", ls="-.", lw=1.2)}


def fmt(v) -> str:
    """A number for tables and generated text: about four significant digits, no exponent for |v| >= 1e-3."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(v):
            return "n/a"
        a = abs(v)
        if a == 0 or a >= 1000:
            return f"{v:.0f}"
        if a < 1e-3:
            return f"{v:.3g}"
        return f"{v:.{max(0, 3 - math.floor(math.log10(a)))}f}"
    return str(v)


def signed(v: float) -> str:
    """A signed percentage for generated text, e.g. '+1.28 %'."""
    return f"{v:+.2f} %"


def to_markdown(df: pd.DataFrame) -> str:
    """A GitHub pipe table (no dependency on `tabulate`)."""
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    rule = "|" + "|".join("--:" if pd.api.types.is_numeric_dtype(df[c]) else "---" for c in df.columns) + "|"
    rows = ["| " + " | ".join(fmt(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join([head, rule, *rows]) + "\n"


def write_table(df: pd.DataFrame, out: Path, name: str = "table") -> None:
    """out/<name>.csv (full precision) and out/<name>.md."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / f"{name}.csv", df.to_csv(index=False))
    atomic_write_text(out / f"{name}.md", to_markdown(df))


def history_figure(panels: Sequence[tuple[str, Sequence[dict]]], path: Path, ylabel: str = "displacement [mm]",
                   xlabel: str = "time [ms]", scale: tuple[float, float] = (1e3, 1e3), ncols: int | None = None) -> None:
    """Panels in rows of `ncols` (default: one row); each curve a dict(t=, y=, label=, **plot kwargs), SI in,
    scaled by `scale` (x, y)."""
    ncols = ncols or len(panels)
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.8 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        fig.delaxes(ax)                          # a panel without curves is no axes (tests/test_figures.py)
    for ax, (title, curves) in zip(axes.flat, panels):
        for c in curves:
            c = dict(c)
            t, y = thin(np.asarray(c.pop("t")), np.asarray(c.pop("y")))
            ax.plot(scale[0] * t, scale[1] * y, **c)
        ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, path)


def thin(t: np.ndarray, y: np.ndarray, buckets: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """A long curve for drawing: per bucket of consecutive samples its smallest and largest value, in
    order, with the first and last sample (so every peak and trough stays where it is; a panel is about
    600 pixels wide). Curves of up to 2 `buckets` samples are returned as they are."""
    n = len(y)
    if y.ndim != 1 or len(t) != n or n <= 2 * buckets:
        return t, y
    size = -(-n // buckets)
    m = n // size * size
    start = np.arange(0, m, size)
    blocks = y[:m].reshape(-1, size)
    tail = np.array([m + y[m:].argmin(), m + y[m:].argmax()] if m < n else [], np.int64)   # the last, shorter bucket
    keep = np.unique(np.concatenate([[0, n - 1], start + blocks.argmin(axis=1), start + blocks.argmax(axis=1), tail]))
    return t[keep], y[keep]


def save(fig, path: Path, extra: dict[str, str] | None = None) -> None:
    """Lay out, write (`save_figure`, with `extra` PNG metadata) and close a figure."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    save_figure(fig, path, extra=extra)


def axes_labels(fig) -> list[dict[str, str]]:
    """Title and axis labels of every axes of a figure (written into a PNG's metadata as `Axes`); a colour
    bar's axes as {"colorbar": its label}."""
    return [{"colorbar": ax.get_ylabel() or ax.get_xlabel()} if getattr(ax, "_colorbar", None) is not None else
            {"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel()} for ax in fig.axes]


def save_figure(fig, path: Path, dpi: int = 120, extra: dict[str, str] | None = None) -> None:
    """Render the figure in memory in the format of path's suffix, write it atomically, close it. A PNG
    carries its axes' labels in its metadata (`Axes`, JSON), so a test can check them without pixels,
    and any `extra` text entries (a picture's `Picture`)."""
    buf = io.BytesIO()
    fmt_ = Path(path).suffix.lstrip(".") or "png"
    meta = {"Axes": json.dumps(axes_labels(fig)), **(extra or {})} if fmt_ == "png" else None
    fig.savefig(buf, format=fmt_, dpi=dpi, metadata=meta)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def reference_curves(refs: Iterable) -> list[dict]:
    """Curves of series / FEM references (objects with name, t, y) in their fixed styles."""
    return [dict(t=r.t, y=r.y, label=r.name, **REF_STYLES.get(r.name.split(" ")[0], REF_STYLES["FEM"])) for r in refs]


ABBREVIATIONS = ("Fig", "Figs", "fig", "Eq", "eq", "e.g", "i.e", "vs", "cf", "approx", "No", "Tab", "Sec")


def sentences(text: str) -> list[str]:
    """The sentences of a generated text: it splits after '.', '!' or '?' and a space, except after an
    abbreviation (`ABBREVIATIONS`: 'Fig. 13' does not split; '0.5 mm' and 'particle.pm' have no space)."""
    out, start = [], 0
    text = text.strip()
    for m in re.finditer(r"[.!?]\s+", text):
        word = re.search(r"([\w.]*)$", text[start:m.start()]).group(1)
        if word.rstrip(".") in ABBREVIATIONS:
            continue
        out.append(text[start:m.start() + 1])
        start = m.end()
    return out + ([text[start:]] if text[start:] else [])


MAX_OPENING = 3                 # sentences: a study README opens with its finding in at most this many


def opening(title: str, summary: str) -> list[str]:
    """The first lines of a study README: its title and its finding in at most `MAX_OPENING` sentences
    (a ValueError naming the count otherwise)."""
    n = len(sentences(summary))
    if not 1 <= n <= MAX_OPENING or "\n" in summary.strip():
        raise ValueError(f"a README opens with one paragraph of 1 to {MAX_OPENING} sentences, not {n}: {summary!r}")
    return [f"# {title}", "", summary.strip(), ""]


def write_readme(out: Path, name: str, title: str, finding: str, quick: bool, tables: Sequence[str] = ("table",),
                 figures: Sequence[str] = (), commands: Sequence[str] = (), notes: Sequence[str] = (),
                 headline: str | None = None, summary: str | None = None) -> None:
    """out/README.md (its `summary` first, at most three sentences from the tables; then the finding in
    full, tables, figures, regeneration commands) and out/headline.json for the index (the full
    finding, or `headline`: the verdict table reads it)."""
    sweep = "the quick sweep" if quick else "the full sweep"
    lines = opening(title, summary) if summary else [f"# {title}", ""]
    lines += [f"*Generated by `python -m studies run {name}{' --quick' if quick else ''}` ({sweep}); "
              "every number below is computed from the table.*", "", "## Details" if summary else "## Finding", "",
              finding, ""]
    for n in notes:
        lines += [n, ""]
    for t in tables:
        lines += [f"## Table `{t}.csv`", "", (out / f"{t}.md").read_text()]
    if figures:
        lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    if commands:
        lines += ["## Representative runs (ParaView)", "", "Written by the study under `runs/`; the same run by hand:", "",
                  "```bash", *commands, "```", ""]
    atomic_write_text(out / "README.md", "\n".join(lines))
    atomic_write_text(out / "headline.json", json.dumps(
        {"name": name, "title": title, "status": "done", "quick": quick, "headline": headline or finding}, indent=2) + "\n")


def reopen(out: Path, summary: str) -> None:
    """Give a README written by `write_readme` the opening it writes with `summary` (computed from the
    committed tables, without a run): the title kept, an earlier opening replaced, '## Finding' renamed
    '## Details'; the rest as it is."""
    text = (out / "README.md").read_text()
    title = text.splitlines()[0]
    rest = text[text.index("\n*Generated by ") + 1:].replace("\n## Finding\n", "\n## Details\n", 1)
    atomic_write_text(out / "README.md", "\n".join(opening(title[2:], summary)) + "\n" + rest)


def opening_of(readme: str) -> str:
    """The paragraph a README opens with (after its title); '' if it opens with anything else."""
    paragraphs = readme.split("\n\n")
    first = paragraphs[1].strip() if len(paragraphs) > 1 and paragraphs[0].startswith("# ") else ""
    return "" if first.startswith(("*Generated", "#", "|", "!")) else first


def write_contradictions(out: Path, items: Sequence[tuple[str, str, str]]) -> None:
    """out/contradictions.json: the paper's claims this study does not reproduce, as (claim, evidence,
    explanation) with the numbers already in; collected into the index by `write_index`."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "contradictions.json", json.dumps(
        [{"claim": c, "evidence": e, "explanation": x} for c, e, x in items], indent=2) + "\n")


def write_skipped(out: Path, name: str, title: str, reason: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "README.md", f"# {title}\n\nSkipped: {reason}.\n")
    atomic_write_text(out / "headline.json", json.dumps(
        {"name": name, "title": title, "status": "skipped", "headline": f"skipped: {reason}"}, indent=2) + "\n")


def _contradictions(root: Path, names: Sequence[str]) -> list[str]:
    """The index section listing every claim of the paper we do not reproduce (from contradictions.json)."""
    rows = []
    for n in names:
        path = root / n / "contradictions.json"
        if path.is_file():
            rows += [(n, c) for c in json.loads(path.read_text())]
    if not rows:
        return []
    lines = ["## Contradictions with the paper", "",
             "Every claim of the paper that we do not reproduce, with our evidence and the study that shows it "
             "(generated from each study's `contradictions.json`).", "",
             "| paper's claim | our evidence | explanation | study |", "|---|---|---|---|"]
    cell = lambda v: str(v).replace("|", "/").replace("\n", " ")
    lines += [f"| {cell(c['claim'])} | {cell(c['evidence'])} | {cell(c['explanation'])} | [{n}]({n}/README.md) |"
              for n, c in rows]
    return lines + [""]


def write_index(root: Path, names: Sequence[str]) -> None:
    """reports/README.md: the verdict table (`verdicts.table`: one row per question, from the studies'
    own findings), then one entry per study with its headline numbers, then the contradictions. It reads
    only the committed study reports, so it is rebuilt without a run."""
    from .verdicts import table
    lines = ["# Studies", "", "*Generated by `python -m studies`; regenerate everything with "
             "`python -m studies run all` (add `--quick` for the reduced sweep, `report` to rebuild from the cache).*", "",
             "## Verdicts", "",
             "One row per question the suite answers. Verdicts: *reproduced* (the claim, or our target, holds within "
             "the stated uncertainty), *contradicted* (it does not, by more than the uncertainty), *model form* (the "
             "difference is the model's own, not numerical), *not comparable* (nothing to compare with), *open* (the "
             "numerical uncertainty exceeds the margin). Each answer is read from the study's finding below.", "",
             *table(root, set(names)), "", "## The studies", ""]
    for n in names:
        path = root / n / "headline.json"
        if not path.is_file():
            lines += [f"### {n}", "", "not run yet: `python -m studies run " + n + "`", ""]
            continue
        h = json.loads(path.read_text())
        sweep = " (quick sweep)" if h.get("quick") else ""
        lines += [f"### [{h['title']}]({n}/README.md){sweep}", "", h["headline"], ""]
    lines += _contradictions(root, names)
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(root / "README.md", "\n".join(lines))
