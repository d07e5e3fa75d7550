"""Figures: every figure function writes a non-empty image; an image is never half written."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, make_problem
from jumpopt import plots
from jumpopt.heuristic import plan_heuristic
from jumpopt.planners import make_planner
from jumpopt.problem import with_overrides
from jumpopt.result import PlanResult

SAMPLES = 401
PNG, PDF, GIF = b"\x89PNG\r\n\x1a\n", b"%PDF", b"GIF8"
FIGURES = {
    "overview": plots.overview_figure,
    "joint_angles": lambda p: plots.joint_figure(p, "q"),
    "joint_velocities": lambda p: plots.joint_figure(p, "qd"),
    "joint_accelerations": lambda p: plots.joint_figure(p, "qdd"),
    "joint_torques": lambda p: plots.joint_figure(p, "tau"),
    "zmp_momentum": plots.zmp_momentum_figure,
    "ground_reaction": plots.ground_reaction_figure,
    "flight": plots.flight_figure,
    "pushoff_strip": plots.pushoff_strip_figure,
}


@pytest.fixture(scope="module")
def results() -> dict[str, PlanResult]:
    """The heuristic and the optimizer on the 10° slope."""
    problem = make_problem(tilt="pi/18", evaluation={"samples": 101})
    optimized = make_planner("collocation").solve(with_overrides(problem, {"method": "collocation"}))
    assert optimized.success, optimized.message
    return {"heuristic": plan_heuristic(problem), "optimized": optimized}


@pytest.fixture(scope="module")
def plans(results):
    return plots.plotted_plans(results, SAMPLES)


def test_the_figure_table_is_complete():
    assert set(FIGURES) == set(plots.FIGURES)


@pytest.mark.parametrize("name", list(FIGURES))
@pytest.mark.parametrize("which", ["heuristic", "optimized"])
def test_each_figure_writes_a_non_empty_image(tmp_path, plans, name, which):
    chosen = {"heuristic": plans[:1], "optimized": plans[1:]}[which]
    figure = FIGURES[name](chosen)
    path = plots.save_figure(figure, tmp_path / f"{name}.png", dpi=60)
    data = path.read_bytes()
    assert data.startswith(PNG) and len(data) > 5000
    assert [p.name for p in tmp_path.iterdir()] == [f"{name}.png"]   # no temporary file left


def test_figures_in_pdf(tmp_path, plans):
    path = plots.save_figure(plots.flight_figure(plans), tmp_path / "flight.pdf")
    assert path.read_bytes().startswith(PDF)


def test_a_figure_in_two_formats_is_laid_out_once(tmp_path, plans):
    """The PNG is the one the figure gives alone; the PDF keeps the PNG's axes where they are."""
    single = plots.joint_figure(plans, "q")
    alone = plots.save_figure(single, tmp_path / "alone.png")
    figure = plots.joint_figure(plans, "q")
    png, pdf = plots.save_formats(figure, tmp_path / "joint_angles", ("png", "pdf"))
    assert (png.name, pdf.name) == ("joint_angles.png", "joint_angles.pdf")
    assert png.read_bytes() == alone.read_bytes() and pdf.read_bytes().startswith(PDF)
    assert [ax.get_position().bounds for ax in figure.axes] == \
        [ax.get_position().bounds for ax in single.axes]


def test_the_animation_is_a_gif_of_the_whole_jump(tmp_path, plans):
    from PIL import Image

    path = plots.write_animation(plans, tmp_path / "jump.gif", frame_step=0.02, dpi=40)
    assert path.read_bytes().startswith(GIF)
    with Image.open(path) as image:
        flight = max(p.result.landing.flight_time for p in plans)
        pushoff = max(p.motion.t[-1] for p in plans)
        assert image.n_frames >= int((pushoff + flight) / 0.02)
    assert [p.name for p in tmp_path.iterdir()] == ["jump.gif"]


def test_a_plan_that_flies_plays_its_own_flight_in_the_animation():
    """The frames of a plan with a flight phase are its own samples, foot and joints, to its
    touchdown on the plane (not the paper's estimate, which ignores the plane); a push-off plan
    keeps the estimate after its take-off."""
    from jumpopt.plane import normal

    problem = make_problem(tilt="pi/18", phases=["pushoff", "flight"])
    flying = plan_heuristic(problem)
    (plan,) = plots.plotted_plans({"heuristic": flying}, 201)
    trajectory = flying.trajectory
    frames = plots._jump_frames(plan, 0.01)
    assert len(frames) == int(np.ceil(trajectory.t[-1] / 0.01)) + 1
    for points, com, time in frames:
        i = int(np.argmin(np.abs(trajectory.t - time)))
        assert time == trajectory.t[i]
        np.testing.assert_allclose(points[:, 0], trajectory.foot[i, :2], atol=1e-12)   # the toe
        np.testing.assert_allclose(com, trajectory.com[i], atol=1e-12)
        heights = normal(problem.tilt) @ points[:, [0, 6]]                   # toe and heel
        assert heights.min() > -1e-6
    assert frames[-1][2] == trajectory.t[-1] and trajectory.phase[-1] == "flight"
    (pushoff,) = plots.plotted_plans({"heuristic": plan_heuristic(make_problem(tilt="pi/18"))},
                                     201)
    estimated = plots._jump_frames(pushoff, 0.01)
    assert estimated[-1][2] > pushoff.motion.t[-1]          # flown on by the paper's estimate


def test_the_flight_estimate_of_a_plan_that_flies_starts_at_its_take_off():
    """The paper's flight estimate (Fig. 7) starts from the last push-off sample, not from the
    last sample of the plan's own flight."""
    flying = plan_heuristic(make_problem(tilt="pi/18", phases=["pushoff", "flight"]))
    (plan,) = plots.plotted_plans({"heuristic": flying}, 201)
    path = plots.plan_flight(plan)
    takeoff = flying.trajectory.select("pushoff")
    np.testing.assert_allclose(path.com[0], takeoff.com[-1], atol=1e-12)
    assert flying.trajectory.com[-1][0] < takeoff.com[-1][0] - 1e-3      # the touchdown: lower
    np.testing.assert_allclose(path.held[0][:, 0], [0.0, 0.0], atol=1e-12)   # the toe on S0


def test_a_flying_plan_drawn_at_its_samples_keeps_its_push_off_motion():
    """A plan that cannot be judged between its samples (paper mode, no interpolant) is drawn at
    its push-off samples, like the dense motion of any other plan: its flight and landing samples
    stay out of the push-off figures."""
    from dataclasses import replace

    problem = with_overrides(make_problem(), {
        "method": "collocation", "phases": ["pushoff", "flight", "landing"],
        "collocation.knots": 12, "flight.knots": 10, "landing.knots": 8,
        "evaluation.mode": "paper"})
    result = make_planner("collocation").solve(problem)
    assert result.success, result.message
    sampled = replace(result, details={k: v for k, v in result.details.items() if k != "stages"})
    (plan,) = plots.plotted_plans({"sampled": sampled})
    pushoff = result.trajectory.select("pushoff")
    assert set(result.trajectory.phase) == {"pushoff", "flight", "landing"}
    assert set(plan.motion.phase) == {"pushoff"} and np.array_equal(plan.motion.t, pushoff.t)


def test_the_animation_blits_the_pixels_of_a_full_redraw(plans):
    """Each GIF frame restores the still background and draws what moves on it: the pixels of
    the frame drawn whole, as matplotlib's Pillow writer draws it."""
    quick = plots.animation_frames(plans, frame_step=0.04, dpi=60)
    whole = plots.animation_frames(plans, frame_step=0.04, dpi=60, blit=False)
    assert len(quick) == len(whole) >= 5
    for fast, slow in zip(quick, whole, strict=True):
        assert fast.mode == slow.mode and fast.size == slow.size
        assert fast.tobytes() == slow.tobytes()
    assert len({frame.tobytes() for frame in quick}) == len(quick)      # the leg moves


def test_the_gif_gives_each_pixel_its_nearest_colour_of_one_palette(tmp_path, plans):
    """Every frame of the GIF is on one palette, and each pixel shows the palette colour nearest
    to its drawn colour: no used palette colour lies closer; the white background stays white."""
    from PIL import Image

    drawn = plots.animation_frames(plans, frame_step=0.04, dpi=60)
    path = plots.write_animation(plans, tmp_path / "jump.gif", frame_step=0.04, dpi=60)
    with Image.open(path) as image:
        shown = []
        for k in range(image.n_frames):
            image.seek(k)
            shown.append(np.asarray(image.convert("RGB"), dtype=np.int64))
    assert len(shown) == len(drawn)
    original = [np.asarray(frame.convert("RGB"), dtype=np.int64) for frame in drawn]
    palette = np.unique(np.concatenate([f.reshape(-1, 3) for f in shown]), axis=0)
    assert len(palette) <= 256
    for before, after in zip(original, shown, strict=True):
        colours, where = np.unique(before.reshape(-1, 3), axis=0, return_index=True)
        given = after.reshape(-1, 3)[where]
        distance = ((colours - given) ** 2).sum(axis=1)
        best = ((colours[:, None, :] - palette[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        assert np.array_equal(distance, best)
        white = (before == 255).all(axis=2)
        assert white.mean() > 0.5 and (after[white] == 255).all()


def test_frames_with_transparency_are_left_to_the_gif_writer():
    from PIL import Image

    frames = [Image.new("RGBA", (4, 3), (255, 0, 0, 128)), Image.new("RGB", (4, 3))]
    assert plots.paletted(frames) is frames
    assert plots.paletted([]) == []


def test_a_failing_drawing_leaves_no_image(tmp_path, plans):
    """A figure that fails while being drawn leaves the old file as it was and no temporary file."""
    from matplotlib.artist import Artist

    class Broken(Artist):
        def draw(self, renderer):
            raise RuntimeError("broken artist")

    target = tmp_path / "overview.png"
    target.write_bytes(b"old image")
    figure = plots.zmp_momentum_figure(plans)
    figure.axes[0].add_artist(Broken())
    with pytest.raises(RuntimeError, match="broken artist"):
        plots.save_figure(figure, target)
    assert target.read_bytes() == b"old image"
    assert [p.name for p in tmp_path.iterdir()] == ["overview.png"]


def test_figures_from_result_files_alone(tmp_path, results):
    """`jumpopt plot`: every figure, both plans overlaid, from their folders alone."""
    read = {name: PlanResult.read(result.write(tmp_path / name)) for name, result in results.items()}
    written = plots.write_figures(read, tmp_path / "figures", formats=("png",), animation=False,
                                  samples=SAMPLES)
    assert sorted(p.name for p in written) == sorted(f"{name}.png" for name in plots.FIGURES)
    assert all(p.stat().st_size > 5000 for p in written)


def test_figures_use_the_agg_canvas_outside_pyplot(plans):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = plots.joint_figure(plans, "tau")
    assert isinstance(figure.canvas, FigureCanvasAgg)
    assert len(figure.axes) == 3 and all(len(ax.lines) >= len(plans) for ax in figure.axes)


def test_joint_limits_are_drawn_and_an_off_scale_zmp_is_clipped(plans):
    torque = plots.joint_figure(plans, "tau")
    limit = plans[0].result.problem.robot.links[1].limits.torque
    levels = {tuple(line.get_ydata()) for line in torque.axes[1].get_lines()}
    assert (limit, limit) in levels and (-limit, -limit) in levels
    heuristic = [p for p in plans if p.result.method == "heuristic"]
    figure = plots.zmp_momentum_figure(heuristic)
    top = figure.axes[0]
    high = top.get_ylim()[1]
    for line in top.get_lines():            # nothing drawn beyond the axis, the exit marked
        ydata = [y for y in line.get_ydata() if y == y]
        assert not ydata or max(ydata) <= high
    assert any(line.get_marker() == "^" for line in top.get_lines())
    assert any("off the scale" in text.get_text() for text in top.texts)


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="figures are drawn on forked workers on Linux")
def test_the_plot_command_draws_on_forked_workers_the_figures_drawn_here(tmp_path, results):
    """`jumpopt plot` as its own process draws the figures on forked workers; drawn here, in
    pytest's process (one after the other), they are the same PNG files, byte for byte."""
    folders = [result.write(tmp_path / name) for name, result in results.items()]
    subprocess.run([sys.executable, "-m", "jumpopt", "plot", *map(str, folders), "--out",
                    str(tmp_path / "forked"), "--no-animation"], check=True, capture_output=True,
                   timeout=300, cwd=REPO)
    read = {folder.name: PlanResult.read(folder) for folder in folders}
    here = plots.write_figures(read, tmp_path / "here", formats=("png",), animation=False)
    assert len(here) >= len(plots.FIGURES)
    for path in here:
        assert path.read_bytes() == (tmp_path / "forked" / path.name).read_bytes(), path.name
