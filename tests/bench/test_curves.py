"""The report's training curves: the mean over seeds on the span they share, and a figure pair per task."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from unibyd.bench.curves import mean_curve, plot_curves


def test_mean_curve_averages_seeds_on_the_span_they_share() -> None:
    # seed A at x 0..2, seed B at x 1..3: the shared span is 1..2
    grid, mean = mean_curve([([0.0, 1.0, 2.0], [0.0, 100.0, 100.0]), ([1.0, 2.0, 3.0], [0.0, 50.0, 50.0])], points=3)
    np.testing.assert_allclose(grid, [1.0, 1.5, 2.0])
    np.testing.assert_allclose(mean, [50.0, 62.5, 75.0])  # A: 100, 100, 100; B: 0, 25, 50
    _, with_nan = mean_curve([([0.0, 1.0], [np.nan, np.nan]), ([0.0, 1.0], [4.0, 6.0])], points=2)
    np.testing.assert_allclose(with_nan, [4.0, 6.0])  # a seed without the value is left out there
    assert mean_curve([([0.0, 1.0], [0.0, 1.0]), ([2.0, 3.0], [0.0, 1.0])])[0].size == 0  # no shared span
    assert mean_curve([([], [])])[0].size == 0


def test_plot_curves_draws_a_figure_pair_per_task_with_trained_entries(tmp_path) -> None:
    def row(task: str, method: str, seed: int) -> dict:
        curve = [{"samples": 2048.0 * k, "time/elapsed": 60.0 * k, "eval/SR": min(1.0, 0.3 * k * (seed + 1)),
                  "episode/length": 10.0 * k} for k in range(1, 5)]  # fmt: skip
        return {"task": task, "method": method, "seed": seed, "SR": 1.0, "curve": curve}

    rows = [row("a/hand", m, s) for m in ("base", "gr") for s in (0, 1)] + [row("b/hand", "gr", 0)]
    rows.append({"task": "c/hand", "method": "retarget", "seed": 0, "SR": 0.0})  # no curve: no figure
    made = plot_curves(rows, tmp_path, ["base", "gr"])
    assert [task for task, _, _ in made] == ["a/hand", "b/hand"]
    for _, overview, seeds in made:
        assert overview.parent == tmp_path and iio.imread(overview).ndim == 3 and iio.imread(seeds).ndim == 3
    assert made[0][1].name == "a__hand_curves.png" and made[0][2].name == "a__hand_curves_seeds.png"
    assert plot_curves(rows[-1:], tmp_path, ["retarget"]) == []


@pytest.mark.parametrize("methods", [["unibyd"], ["unibyd", "no_vmorph"], ["base", "se", "gr", "gr_lsc", "unibyd"]])
def test_figure_titles_stay_inside_the_figure_for_a_long_task_name(tmp_path, monkeypatch, methods: list[str]) -> None:
    """A mixed-hands task name has no space to break at; a title wider than its figure is cut at both edges."""
    import matplotlib.pyplot as plt

    from unibyd.bench import curves

    figures = []
    monkeypatch.setattr(curves, "_save", lambda fig, path: figures.append(fig) or path)
    task = "cubesmall_lift/panda_gripper_glb+inspire_hand_right+allegro_hand_right"
    curve = [
        {"samples": 2048.0 * k, "time/elapsed": 60.0 * k, "eval/SR": 0.2 * k, "episode/length": 10.0} for k in (1, 2)
    ]
    plot_curves([{"task": task, "method": m, "seed": 0, "SR": 1.0, "curve": curve} for m in methods], tmp_path, methods)
    assert len(figures) == 2
    for fig in figures:
        fig.canvas.draw()
        box, page = fig._suptitle.get_window_extent(fig.canvas.get_renderer()), fig.bbox
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1, (box, page)
        assert task in fig._suptitle.get_text().replace("\n", "")  # wrapped, not shortened
        plt.close(fig)  # `_save` was replaced, so nothing else closes it


@pytest.mark.parametrize("points", [1, 5])
def test_mean_curve_of_one_seed_is_that_seed(points: int) -> None:
    grid, mean = mean_curve([([0.0, 4.0], [0.0, 8.0])], points=points)
    np.testing.assert_allclose(mean, 2.0 * grid)
