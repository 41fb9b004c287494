"""Committed figures cannot regress silently: every PNG under reports/ opens with a sane size, and every
figure that carries its axes' labels (`report.save_figure` writes them into the PNG's metadata) has
an x label on every axes and a y label on at least one; every figure carries that metadata (the last
drawn before it existed were redrawn by the full sweep of 2026-12-21)."""
from __future__ import annotations

import json
import re

import matplotlib.pyplot as plt
import pytest
from PIL import Image

from studies.engine.report import save_figure
from conftest import ROOT

FIGURES = sorted((ROOT / "reports").rglob("*.png"))


def labels_of(path) -> list[dict] | None:
    text = Image.open(path).text
    return json.loads(text["Axes"]) if "Axes" in text else None


def check_labels(path, name: str) -> None:
    """An x label on every axes, a y label on at least one (shared y axes label the first only); a colour bar
    has its label."""
    axes = labels_of(path)
    bars = [a for a in axes or [] if "colorbar" in a]
    assert all(b["colorbar"] for b in bars), f"{name}: a colour bar without a label"
    axes = [a for a in axes or [] if "colorbar" not in a]
    assert axes and all(a["xlabel"] for a in axes), f"{name}: an axes without an x label: {axes}"
    assert any(a["ylabel"] for a in axes), f"{name}: no y label: {axes}"


@pytest.mark.parametrize("path", FIGURES, ids=[str(p.relative_to(ROOT / "reports")) for p in FIGURES])
def test_a_committed_figure_opens_and_labels_its_axes(path):
    with Image.open(path) as im:
        w, h = im.size
    assert 300 <= w <= 4000 and 200 <= h <= 4000, (w, h)
    name = str(path.relative_to(ROOT / "reports"))
    assert labels_of(path) is not None, f"{name}: drawn without report.save_figure's axis metadata"
    check_labels(path, name)
    if "Picture" in Image.open(path).text:
        check_picture(path, name)


def check_picture(path, name: str) -> None:
    """A picture of a frame (`studies.engine.pictures`): a colour bar naming its field and unit, the
    deformation scale in the title, the axes in mm, the run it was made from."""
    with Image.open(path) as im:
        meta = json.loads(im.text["Picture"])
    assert re.fullmatch(rf"{meta['field']} \[\S+\]", meta["colorbar"]), f"{name}: colour bar {meta['colorbar']!r}"
    assert f"deformation x {meta['deformation_scale']:g}" in meta["title"], f"{name}: {meta['title']!r}"
    assert all(a["xlabel"] == "x [mm]" and a["ylabel"] == "y [mm]" for a in labels_of(path)[:1]), name
    assert meta["source"], f"{name}: which run made it?"


PICTURES = ("validation/b4_damage_peak.png", "validation/b4_damage_end.png", "rc_beam/picture_damage.png",
            "mesh_dependence/picture_von_mises_peak.png", "mesh_dependence/picture_damage_end.png")


@pytest.mark.parametrize("name", PICTURES)
def test_the_committed_pictures_state_field_unit_and_scale(name):
    path = ROOT / "reports" / name
    assert "Picture" in Image.open(path).text, name
    check_picture(path, name)


def test_a_picture_without_its_unit_is_caught(tmp_path):
    from PIL import PngImagePlugin
    info = PngImagePlugin.PngInfo()
    info.add_text("Axes", json.dumps([{"title": "t (deformation x 10)", "xlabel": "x [mm]", "ylabel": "y [mm]"}]))
    info.add_text("Picture", json.dumps({"field": "damage", "colorbar": "damage", "deformation_scale": 10,
                                         "title": "t (deformation x 10)", "source": "a run"}))
    Image.new("RGB", (400, 300)).save(tmp_path / "p.png", pnginfo=info)
    with pytest.raises(AssertionError, match="colour bar"):
        check_picture(tmp_path / "p.png", "p.png")


def test_save_figure_writes_the_labels_and_an_unlabelled_axes_is_caught(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set(xlabel="t [s]")
    save_figure(fig, tmp_path / "f.png")
    assert labels_of(tmp_path / "f.png") == [{"title": "", "xlabel": "t [s]", "ylabel": ""}]
    with pytest.raises(AssertionError, match="no y label"):
        check_labels(tmp_path / "f.png", "f.png")
