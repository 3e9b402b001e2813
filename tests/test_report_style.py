"""What makes the report readable with 14 strategies: a colour (and dash) per strategy that stays the same in
every figure, legends outside the tracks, per-walk figures large enough to read, tables that scroll instead of
overflowing, and ``evaluate --floor-plan IMAGE --plan-extent-m ...`` for sites whose logs ship no plan."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest

import eval_doubles as D
from indoornav import InputError, plots
from indoornav.cli import main
from indoornav.commands.evaluate import floor_plan_arg
from indoornav.locate import strategies


def test_every_strategy_has_its_own_colour_and_keeps_it():
    names = [n for n, _, _ in strategies()]
    assert len(names) >= 14
    index = plots._style_index(names)
    colours = {plots.colour(index[n]) for n in names}
    assert len(colours) == len(names)
    # dr (A) and G, and B and H, were drawn alike before.
    assert plots.colour(index["dr"]) != plots.colour(index["dr+wifi+mm@wifi"])
    assert plots.colour(index["wifi"]) != plots.colour(index["dr+wifi+mm@dr+wifi"])
    # A strategy's colour does not depend on which others are in the figure, nor on their order.
    alone = plots._style_index(["dr+wifi+mm@dr+wifi"])
    assert alone["dr+wifi+mm@dr+wifi"] == index["dr+wifi+mm@dr+wifi"]
    reordered = plots._style_index(list(reversed(names)))
    assert reordered == index
    # Labels that are not strategies take free places, never a strategy's.
    mixed = plots._style_index(["mine", "dr"])
    assert mixed["dr"] == index["dr"] and mixed["mine"] != index["dr"]
    assert {plots.linestyle(k) for k in range(len(names))} == {"-", "--"}


def _png_size(fig, dpi):
    from PIL import Image

    with Image.open(io.BytesIO(plots.png_bytes(fig, dpi=dpi))) as im:
        return im.size


def test_the_per_walk_figure_is_larger_and_its_legend_is_outside_the_tracks():
    names = [n for n, _, _ in strategies()]
    t = np.linspace(0, 60, 30)
    truth = np.c_[np.linspace(0, 30, 5), np.linspace(0, 20, 5)]
    tracks = {n: (np.linspace(0, 30, 30) + k, np.linspace(0, 20, 30)) for k, n in enumerate(names)}
    errors = {n: (t, np.abs(np.sin(t + k))) for k, n in enumerate(names)}
    fig = plots.plot_walk(truth, tracks, errors, None, title="w")
    w, h = _png_size(fig, 72)
    assert w >= 1000 and h >= 430, (w, h)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        assert legend.x0 >= box.x1, "the legend overlaps an axes"
    assert len(fig.legends[0].get_texts()) == len(names) + 2  # the strategies, truth points and start


def _plan(tmp_path):
    from matplotlib.image import imsave

    img = tmp_path / "plan.png"
    imsave(img, np.random.default_rng(1).random((30, 40)), cmap="gray")
    return img


def test_floor_plan_arguments_are_checked(tmp_path):
    img = _plan(tmp_path)
    assert floor_plan_arg(None, None) is None
    plan = floor_plan_arg(str(img), "-5,2.5,40,30")
    assert plan.extent_m == (-5.0, 35.0, 2.5, 32.5)
    for image, extent, needle in [
        (str(img), None, "go together"),
        (None, "0,0,1,1", "go together"),
        (str(tmp_path / "missing.png"), "0,0,1,1", "no such file"),
        (str(img), "0,0,40", "four numbers"),
        (str(img), "0,0,-40,30", "positive"),
        (str(img), "0,0,nan,30", "positive"),
    ]:
        with pytest.raises(InputError, match=needle):
            floor_plan_arg(image, extent)
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    with pytest.raises(InputError, match="not an image"):
        floor_plan_arg(str(text), "0,0,1,1")


def test_evaluate_draws_a_given_floor_plan_and_the_tables_scroll(tmp_path, monkeypatch, capsys):
    from indoornav import strategies as S

    saved = dict(S._REGISTRY)
    S._REGISTRY.clear()
    S.register("fake", D.truth_plus_noise, label="T", description="truth plus seeded noise", needs_map=False)
    drawn = []
    real = plots._plan_image
    monkeypatch.setattr(plots, "_plan_image", lambda path: drawn.append(path) or real(path))
    try:
        data = tmp_path / "data" / "F1" / "path_data_files"  # no floor_info.json: the logs ship no plan
        for name in ("w", "v"):
            D.write_ilc_log(data / f"{name}.txt", waypoints=((0, 0, 0), (4, 4, 0), (8, 4, 4)))
        img = _plan(tmp_path)
        args = ["evaluate", str(tmp_path / "data"), "--protocol", "loo", "--strategies", "fake", "--no-progress"]
        assert main([*args, "--report", str(tmp_path / "r0")]) == 0
        assert drawn == []
        assert main([*args, "--report", str(tmp_path / "r1"), "--floor-plan", str(img), "--plan-extent-m", "0,0,40,30"]) == 0
        assert drawn and all(p == str(img.resolve()) for p in drawn)
        html = (tmp_path / "r1" / "index.html").read_text()
        assert '<div class="wide"><table id="summary">' in html and '<div class="wide"><table id="per-walk">' in html
        assert ".wide{overflow-x:auto" in html
        assert main([*args, "--floor-plan", str(img)]) == 2
        assert "go together" in capsys.readouterr().err
    finally:
        S._REGISTRY.clear()
        S._REGISTRY.update(saved)


def test_the_summary_table_of_every_strategy_is_split_to_fit_the_page():
    from indoornav.report import MAX_TABLE_STRATEGIES, _summary_table

    names = [n for n, _, _ in strategies()]
    stats = {"mean_m": 1.0, "rms_m": 1.5, "p75_m": 2.0, "p80_m": 2.5, "coverage": 1.0}
    result = {
        "devices": ["phone"],
        "strategies": {n: {"per_device": {"phone": stats}, "overall": stats, "general": stats} for n in names},
    }
    html = _summary_table(result)
    tables = re.findall(r'<table id="(summary[-0-9]*)">(.*?)</table>', html, re.S)
    assert [t for t, _ in tables][0] == "summary" and len(tables) == -(-len(names) // MAX_TABLE_STRATEGIES)
    columns = [body.split("</thead>")[0].count("<th>") for _, body in tables]
    assert sum(columns) == len(names) and max(columns) <= MAX_TABLE_STRATEGIES and max(columns) - min(columns) <= 1
    for _, body in tables:  # every part has the full set of rows
        assert body.count("<tr") == tables[0][1].count("<tr")
