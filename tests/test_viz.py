"""Figures: the expected artists on hand-made traces, ellipse geometry, GIF frames."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Polygon
from PIL import Image

from vo_gym.evaluation import EpisodeRecord, EpisodeTrace, Summary, summarize, viz
from vo_gym.evaluation.viz import animation
from vo_gym.geometry import velocity_obstacle


def make_trace(steps: int = 30, dt: float = 0.1, plan: bool = True, shift: float = 0.0):
    """A robot driving along x at 1 m/s past two obstacles crossing in y."""
    t = np.arange(steps + 1) * dt
    robot = np.column_stack([t * 1.0, np.full_like(t, shift)])
    vel = np.tile([1.0, 0.0], (steps + 1, 1))
    obs = np.stack(
        [np.column_stack([np.full_like(t, 1.5), -2.0 + t]), np.column_stack([2.5 + 0 * t, 2 - t])],
        axis=1,
    )
    horizon, tracks = 5, 2
    planned = robot[:steps, None, :] + np.arange(horizon + 1)[None, :, None] * [0.1, 0.0]
    f_pos = obs[:steps, :, None, :] + np.arange(horizon)[None, None, :, None] * [0.0, 0.1]
    f_cov = np.broadcast_to(np.diag([0.01, 0.04]), (steps, tracks, horizon, 2, 2)).copy()
    walls = np.array(
        [[[-1, -3], [4, -3]], [[4, -3], [4, 3]], [[4, 3], [-1, 3]], [[-1, 3], [-1, -3]]]
    )
    return EpisodeTrace(
        seed=7,
        env_id="test",
        reset_options={},
        dt=dt,
        robot_radius=0.3,
        max_speed=1.5,
        max_accel=1.5,
        time=t,
        robot_position=robot,
        robot_velocity=vel,
        robot_heading=np.zeros(steps + 1),
        steer=np.zeros((steps + 1, 2)),
        obstacle_ids=np.array([0, 1]),
        obstacle_radii=np.array([0.4, 0.5]),
        obstacle_positions=obs,
        obstacle_velocities=np.zeros_like(obs),
        goal=np.array([3.0, 0.0]),
        start=np.array([0.0, 0.0]),
        walls=walls.astype(float),
        static_circles=np.zeros((0, 3)),
        actions=np.zeros((steps, 2), np.float32),
        rewards=np.zeros(steps),
        clearance=np.ones(steps),
        chosen_velocity=np.tile([1.0, 0.0], (steps, 1)),
        planned_positions=planned if plan else np.zeros((steps, 0, 2)),
        forecast_ids=np.tile([0, 1], (steps, 1)),
        forecast_positions=f_pos if plan else np.zeros((steps, 0, 0, 2)),
        forecast_cov=f_cov if plan else np.zeros((steps, 0, 0, 2, 2)),
        forecast_radii=np.full((steps, tracks, horizon), 0.5),
        outcome="success",
        collision_with="",
    )


def _record(seed: int, outcome: str) -> EpisodeRecord:
    success = outcome == "success"
    return EpisodeRecord(
        seed, outcome, "" if success else "obstacle:0", 10, 1.0, 1.0 if success else math.nan,
        2.0, 1.1, 0.5, 0.3, 0.1, 1.0, 2.0, 3.0, 0, 1.0,
    )  # fmt: skip


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _lines(ax) -> list[Line2D]:
    return [a for a in ax.get_children() if isinstance(a, Line2D)]


def test_plot_episode_draws_paths_marks_discs_and_labels() -> None:
    trace = make_trace()
    ax = viz.plot_episode(trace, time_marks=1.0)
    # start, goal, 2 obstacle paths, robot path, robot marks
    assert len(ax.lines) == 6
    robot_marks = ax.lines[-1]
    np.testing.assert_allclose(robot_marks.get_xdata(), [0.0, 1.0, 2.0, 3.0])
    collections = ax.collections
    assert sum(isinstance(c, LineCollection) for c in collections) == 1  # walls
    patch_sets = [c for c in collections if isinstance(c, PatchCollection)]
    assert [len(c.get_paths()) for c in patch_sets] == [8, 4]  # 2 obstacles x 4 marks, robot
    assert len(ax.patches) == 1  # the robot's final disc
    assert [t.get_text() for t in ax.texts] == ["1 s", "2 s", "3 s"]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_aspect() == 1.0
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["start", "goal", "obstacles", "robot (success)"]


def test_plot_episode_marks_follow_the_interval() -> None:
    ax = viz.plot_episode(make_trace(), time_marks=0.5, show_obstacles=False, annotate=False)
    assert len(ax.lines) == 4  # start, goal, robot path, marks
    np.testing.assert_allclose(ax.lines[-1].get_xdata(), np.arange(0.0, 3.01, 0.5))
    assert len(ax.texts) == 0
    with pytest.raises(ValueError, match="time_marks"):
        viz.plot_episode(make_trace(), time_marks=0.0)


def test_compare_trajectories_one_path_per_planner() -> None:
    traces = {"vo": make_trace(), "vo-mpc": make_trace(shift=0.5)}
    ax = viz.compare_trajectories(traces)
    # start, goal, 2 obstacle paths, then path + marks per planner
    assert len(ax.lines) == 8
    np.testing.assert_allclose(ax.lines[-2].get_ydata(), 0.5)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[-2:] == ["vo: success, 3.0 s", "vo-mpc: success, 3.0 s"]
    with pytest.raises(ValueError, match="traces"):
        viz.compare_trajectories({})


def test_plot_velocity_obstacles_draws_cones_rv_and_choice() -> None:
    vos = velocity_obstacle(
        [0.0, 0.0], [[3.0, 0.0], [0.0, 4.0]], [[-0.5, 0.0], [0.0, -0.3]], [0.8, 0.9]
    )
    chosen = np.array([0.6, -0.6])
    ax = viz.plot_velocity_obstacles(
        vos, chosen, current_velocity=[0.5, 0.0], max_delta_v=0.3, max_speed=1.5, length=4.0
    )
    polygons = [p for p in ax.patches if isinstance(p, Polygon)]
    assert len(polygons) == 2
    np.testing.assert_allclose(polygons[0].get_xy()[:-1], vos.polygon(4.0)[0])
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
    radii = sorted(c.get_radius() for c in circles)
    assert radii == pytest.approx([0.3, 1.5])  # RV disc and the speed limit
    chosen_marker = [ln for ln in ax.lines if ln.get_label() == "chosen v"]
    np.testing.assert_allclose(chosen_marker[0].get_xydata()[0], chosen)
    assert ax.get_xlabel() == "v_x [m/s]"


def test_plot_velocity_obstacles_from_plan_debug() -> None:
    from planners.base import PlanDebug

    vos = velocity_obstacle([0.0, 0.0], [3.0, 1.0], [0.0, 0.0], 1.0, tau=3.0)
    debug = PlanDebug(
        chosen_velocity=np.array([1.0, -0.4]),
        ideal_velocity=np.array([1.2, 0.0]),
        velocity_obstacles=vos,
    )
    ax = viz.plot_velocity_obstacles(debug)
    labels = [ln.get_label() for ln in ax.lines]
    assert "chosen v" in labels and "ideal v" in labels
    assert sum(isinstance(p, Polygon) for p in ax.patches) == 1


def test_plot_forecast_ellipses_are_the_sigma_contours() -> None:
    angle = math.radians(30.0)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    cov = rot @ np.diag([0.09, 0.01]) @ rot.T

    class Forecast:  # the fields viz reads from vo_gym.prediction.Forecast
        positions = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]] * 2) + np.array(
            [[[0, 0]], [[0, 3]]]
        )
        position_cov = np.broadcast_to(cov, (2, 3, 2, 2))

    ax = viz.plot_forecast(Forecast(), sigmas=(1.0, 2.0))
    ellipses = [p for p in ax.patches if isinstance(p, Ellipse)]
    assert len(ellipses) == 2 * 3 * 2
    assert len(ax.lines) == 2
    inv = np.linalg.inv(cov)
    for ellipse, n_sigma in zip(ellipses[:2], (1.0, 2.0), strict=True):
        theta = np.linspace(0.0, 2 * math.pi, 50)
        unit_circle = np.column_stack([np.cos(theta), np.sin(theta)])
        boundary = ellipse.get_patch_transform().transform(unit_circle) - ellipse.center
        mahalanobis = np.sqrt(np.einsum("ni,ij,nj->n", boundary, inv, boundary))
        np.testing.assert_allclose(mahalanobis, n_sigma, rtol=1e-9)
    assert ellipses[0].width == pytest.approx(2 * 0.3)


def test_plot_plan_and_bench() -> None:
    ax = viz.plot_plan(make_trace().planned_positions[3])
    assert len(ax.lines) == 1 and len(ax.lines[0].get_xdata()) == 6
    with pytest.raises(ValueError, match="planned_positions"):
        viz.plot_plan(np.zeros((3, 3)))
    s: Summary = summarize([_record(0, "success"), _record(1, "collision")])
    ax = viz.plot_bench({("vo", "a"): s, ("vo-mpc", "a"): s, ("vo", "b"): s, ("vo-mpc", "b"): s})
    assert len(ax.patches) == 4
    assert [p.get_height() for p in ax.patches] == pytest.approx([0.5] * 4)
    # all successes: the Wilson upper bound rounds to a hair below 1.0
    perfect = summarize([_record(i, "success") for i in range(100)])
    ax = viz.plot_bench({("vo", "a"): perfect})
    assert ax.patches[0].get_height() == pytest.approx(1.0)


def test_animate_episode_writes_a_multi_frame_gif(tmp_path) -> None:
    path = viz.animate_episode(make_trace(), tmp_path / "ep.gif", max_frames=10)
    assert path.exists()
    with Image.open(path) as gif:
        assert gif.n_frames == 9  # states 0, 4, ..., 28, then the last (30)
    plain = viz.animate_episode(make_trace(plan=False), tmp_path / "plain.gif", max_frames=5)
    with Image.open(plain) as gif:
        assert gif.n_frames > 1


def test_animate_episode_writes_an_mp4_with_the_video_extra(tmp_path) -> None:
    # `make install` installs the [video] extra, whose imageio-ffmpeg wheel ships ffmpeg
    assert animation.ffmpeg_path() is not None
    path = viz.animate_episode(make_trace(), tmp_path / "ep.mp4", max_frames=10)
    data = path.read_bytes()
    assert len(data) > 1000
    assert data[4:8] == b"ftyp"  # an ISO base media (MP4) file


def test_animate_episode_rejects_bad_paths(tmp_path, monkeypatch) -> None:
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        viz.animate_episode(make_trace(), tmp_path / "ep.avi")
    monkeypatch.setattr(animation, "ffmpeg_path", lambda: None)
    with pytest.raises(RuntimeError, match="ffmpeg"):
        viz.animate_episode(make_trace(), tmp_path / "ep.mp4")


def test_importing_vo_gym_does_not_import_matplotlib() -> None:
    code = (
        "import sys, vo_gym, vo_gym.evaluation, vo_gym.evaluation.viz, vo_gym.experiments.seed; "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_one_colour_per_planner_in_every_figure() -> None:
    from matplotlib.colors import to_hex

    assert (
        viz.planner_color("VO-MPC") == viz.planner_color("vo_mpc") == viz.PLANNER_COLORS["vo-mpc"]
    )
    assert viz.planner_color("VO  TG") == viz.PLANNER_COLORS["vo tg"]
    assert viz.planner_color("my-planner") == viz.planner_color("My-Planner")  # from the name
    assert len(set(viz.PLANNER_COLORS.values())) == len(viz.PLANNER_COLORS)
    # The same planner gets the same colour whatever the order or the figure.
    for order in (("VO", "VO-MPC"), ("VO-MPC", "VO")):
        ax = viz.compare_trajectories({name: make_trace() for name in order})
        paths = {ln.get_label().split(":")[0]: ln for ln in ax.lines if ":" in ln.get_label()}
        for name, line in paths.items():
            assert to_hex(line.get_color()) == viz.planner_color(name)
    s = summarize([_record(0, "success"), _record(1, "collision")])
    ax = viz.plot_bench({("vo-mpc", "a"): s, ("vo", "a"): s})
    assert [to_hex(p.get_facecolor()) for p in ax.patches] == [
        viz.PLANNER_COLORS["vo-mpc"],
        viz.PLANNER_COLORS["vo"],
    ]


def test_plot_bench_slants_the_scenario_names() -> None:
    s = summarize([_record(0, "success")])
    envs = ["vo_gym/HighwayRamp-v1", "vo_gym/Irregular-v1", "vo_gym/Crossing-v1"]
    ax = viz.plot_bench({(p, e): s for p in ("vo", "vo-mpc") for e in envs})
    labels = ax.get_xticklabels()
    assert [t.get_text() for t in labels] == ["HighwayRamp-v1", "Irregular-v1", "Crossing-v1"]
    assert all(t.get_rotation() == pytest.approx(30.0) and t.get_ha() == "right" for t in labels)
    fig = ax.figure
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in labels]
    assert not any(a.overlaps(b) for a, b in itertools.pairwise(boxes))


def test_obstacle_paths_carry_direction_arrows() -> None:
    from matplotlib.quiver import Quiver

    ax = viz.plot_episode(make_trace())
    (arrows,) = [c for c in ax.collections if isinstance(c, Quiver)]
    assert arrows.N == 2 * 3  # OBSTACLE_ARROWS per obstacle
    directions = np.column_stack([arrows.U, arrows.V])
    # obstacle 0 moves up (+y), obstacle 1 down (-y)
    np.testing.assert_allclose(directions[:3], [[0.0, 1.0]] * 3, atol=1e-12)
    np.testing.assert_allclose(directions[3:], [[0.0, -1.0]] * 3, atol=1e-12)
    ax = viz.plot_episode(make_trace(), show_obstacles=False)
    assert not [c for c in ax.collections if isinstance(c, Quiver)]


def _label_clear_of_bodies(ax, trace, compare_with=()) -> float:
    """The smallest gap [m] between a time label's centre and any disc (the robot's at its
    marks, the obstacles' at the label's time), and the other traces' paths."""
    gaps = []
    for text in ax.texts:
        seconds = float(text.get_text().split()[0])
        k = int(np.argmin(np.abs(trace.time - seconds)))
        at = np.asarray(text.get_position())
        gaps.append(np.hypot(*(trace.robot_position[k] - at)) - trace.robot_radius)
        q = trace.obstacle_positions[k]
        gaps.extend(np.hypot(*(q - at).T) - trace.obstacle_radii)
        for other in compare_with:
            gaps.append(np.min(np.hypot(*(other.robot_position - at).T)))
    return float(np.min(gaps))


def test_time_labels_sit_clear_of_the_discs_and_the_other_paths() -> None:
    trace = make_trace()
    ax = viz.plot_episode(trace, time_marks=1.0)
    assert len(ax.texts) == 3
    assert _label_clear_of_bodies(ax, trace) > 0.1  # [m]: beside the discs, not on them
    other = make_trace(shift=0.5)  # a second path just above the first
    ax = viz.compare_trajectories({"vo": trace, "vo-mpc": other})
    assert _label_clear_of_bodies(ax, trace, [other]) > 0.1
    plt.close("all")


def test_time_labels_do_not_crowd_a_slow_start() -> None:
    trace = make_trace(steps=30)
    slow = trace.robot_position.copy()
    slow[:, 0] *= 0.3  # 0.3 m/s: the 1 s marks are 0.3 m apart
    trace.robot_position[:] = slow
    ax = viz.plot_episode(trace, time_marks=1.0)
    # the first label, then none within TIME_LABEL_SPACING (1 m) of path: 2 s and 3 s
    # are 0.3 and 0.6 m further on
    assert [t.get_text() for t in ax.texts] == ["1 s"]
    plt.close("all")


def test_animation_frames_are_large_with_the_legend_outside(tmp_path, monkeypatch) -> None:
    captured = {}
    real = animation._write_gif

    def keep(frames, path, fps):
        captured["frames"] = frames
        real(frames, path, fps)

    monkeypatch.setattr(animation, "_write_gif", keep)
    path = viz.animate_episode(make_trace(), tmp_path / "ep.gif", max_frames=4)
    with Image.open(path) as gif:
        assert gif.size == (900, 600)
    # The legend is drawn right of the arena: the frame's right quarter has the legend's
    # text (dark pixels) while the axes' own box ends before it.
    frame = np.asarray(captured["frames"][0])[..., :3].astype(float)
    right = frame[:, int(0.8 * frame.shape[1]) :]
    assert (right.sum(axis=2) < 300).sum() > 200, "no legend right of the axes"
