"""The colour language: WCAG contrast of every label against its tag, labels that do not overlap, and the
axis rule of the convergence panel."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import EXAMPLES

from skyroute.io import load_scenario
from skyroute.viz.plan import convergence_bands, use_log_axis
from skyroute.viz.style import composite, contrast_ratio, new_figure, plt, relative_luminance, text_colour_on
from skyroute.viz.world import draw_world, label_point, spread_labels

WORLDS = sorted(p.stem for p in EXAMPLES.glob("*.toml")
                if "[bounds]" in p.read_text() and "mesh" not in p.stem)  # the mesh world has no labels to check


def test_wcag_reference_values():
    assert contrast_ratio("black", "white") == pytest.approx(21.0)
    assert contrast_ratio("#123456", "#123456") == pytest.approx(1.0)
    assert relative_luminance("#ff0000") == pytest.approx(0.2126)
    # #767676 is the lightest grey that passes AA on white (4.54:1), #777777 just fails (4.48:1).
    assert contrast_ratio("#767676", "white") == pytest.approx(4.54, abs=0.01)
    assert contrast_ratio("#777777", "white") == pytest.approx(4.48, abs=0.01)


def test_text_colour_is_the_better_of_black_and_white():
    rng = np.random.default_rng(0)
    for rgb in rng.uniform(size=(200, 3)):
        c = text_colour_on(rgb)
        other = "white" if c == "black" else "black"
        assert contrast_ratio(c, rgb) >= contrast_ratio(other, rgb)
        assert contrast_ratio(c, rgb) >= 4.5  # max(black, white) is never below sqrt(21) - 0.05 ~ 4.58


def test_composite_over_white():
    assert composite("#000000", 0.25) == pytest.approx((0.75, 0.75, 0.75))
    assert composite((1.0, 0.0, 0.0, 0.5)) == pytest.approx((1.0, 0.5, 0.5))


def _labels(world: str):
    s = load_scenario(EXAMPLES / f"{world}.toml")
    fig, axes = new_figure(1)
    ax = axes[0][0]
    texts = draw_world(ax, s)
    spread_labels(ax, texts)
    fig.canvas.draw()
    return fig, ax, texts


@pytest.fixture(scope="module")
def labelled():
    """``_labels(world)`` drawn once per world for both checks below, the figures closed at the end."""
    drawn = {}
    yield lambda world: drawn[world] if world in drawn else drawn.setdefault(world, _labels(world))
    for fig, _, _ in drawn.values():
        plt.close(fig)


@pytest.mark.parametrize("world", WORLDS)
def test_every_world_label_reads_on_its_tag(world, labelled):
    fig, ax, texts = labelled(world)
    for t in texts:
        patch = t.get_bbox_patch()
        assert patch is not None, t.get_text()
        bg = composite(patch.get_facecolor())
        ratio = contrast_ratio(t.get_color(), bg)
        assert ratio >= 4.5, f"{world}: {t.get_text()!r} at {ratio:.2f}:1"


@pytest.mark.parametrize("world", WORLDS)
def test_world_labels_do_not_overlap(world, labelled):
    fig, ax, texts = labelled(world)
    r = fig.canvas.get_renderer()
    boxes = [t.get_bbox_patch().get_window_extent(r) for t in texts]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), f"{world}: {texts[i].get_text()!r} over {texts[j].get_text()!r}"


def test_label_of_a_u_shape_sits_inside_it():
    s = load_scenario(EXAMPLES / "paper_2d.toml")
    u = next(sh for sh in s.obstacles if sh.name == "U-threat")
    from skyroute.core.outline import outline_xy

    outline = outline_xy(u)
    at = label_point(outline)
    assert u.sdf(at[None, :])[0] < 0  # inside the U's arm, not at its (empty) centroid
    assert u.sdf(outline.mean(axis=0)[None, :])[0] > 0  # the old label point was outside the shape


def test_log_axis_only_when_decades():
    assert not use_log_axis([1.0, 2.0, 50.0])
    assert use_log_axis([1.0, 2.0, 150.0])
    assert not use_log_axis([0.0, 1e4])  # a zero cannot sit on a log axis


def _run(best, mean):
    return SimpleNamespace(history_best=np.asarray(best, float), history_mean=np.asarray(mean, float))


def test_convergence_bands_over_seeds():
    runs = [_run([5, 4, 3], [9, 8, 7]), _run([6, 2], [10, 6]), _run([4, 4, 4, 1], [8, 8, 8, 5])]
    b = convergence_bands(runs)
    # Independent: best-so-far padded with its last value, the iteration mean left out after a run ends.
    best = np.array([[5, 4, 3, 3], [6, 2, 2, 2], [4, 4, 4, 1]], float)
    assert b["iteration"].tolist() == [1, 2, 3, 4]
    assert np.allclose(b["best_mean"], best.mean(axis=0))
    assert np.allclose(b["best_lo"], best.min(axis=0)) and np.allclose(b["best_hi"], best.max(axis=0))
    assert np.allclose(b["mean_mean"], [9, 22 / 3, 7.5, 5])
    assert np.allclose(b["mean_lo"], [8, 6, 7, 5]) and np.allclose(b["mean_hi"], [10, 8, 8, 5])
    assert convergence_bands([_run([], [])]) == {}


@pytest.mark.parametrize("world", ["paper_3d", "shapes_2d"])
def test_world_labels_stay_inside_the_map(world):
    fig, ax, texts = _labels(world)
    try:
        r = fig.canvas.get_renderer()
        frame = ax.get_window_extent(r)
        for t in texts:
            b = t.get_window_extent(r)
            assert frame.x0 - 1 <= b.x0 and b.x1 <= frame.x1 + 1 and frame.y0 - 1 <= b.y0 and b.y1 <= frame.y1 + 1, t.get_text()
    finally:
        plt.close(fig)
