"""vo_gym/Crowd-v1, the reactive people of envs.motion.crowd and vo_gym.experiments.crowdnav."""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import planners
import vo_gym  # noqa: F401  (registers the ids)

pytest.importorskip("pyrvo")

from envs.motion.crowd import OrcaCrowd, SocialForceCrowd, preferred_velocities
from envs.scenarios.crowd import (
    CrowdConfig,
    crowdnav_case,
    draw_people,
    norms,
    segment_gaps,
)
from vo_gym.experiments.crowdnav import (
    CaseResult,
    PlannerVariant,
    crowdnav_env,
    crowdnav_metrics,
    format_crowdnav_table,
    read_case_rows,
    run_case,
    run_crowdnav,
)


def crowdnav_rollout(scene: str, planner: str, cases: range, **kw: object) -> list[CaseResult]:
    env = crowdnav_env(scene, **kw)
    policy = planners.make(planner, env)
    return [run_case(env, policy, i) for i in cases]


# ------------------------------------------------------------------ test cases


@pytest.mark.parametrize("scene", ["circle_crossing", "square_crossing"])
@pytest.mark.parametrize("case", [0, 1, 17, 499])
def test_case_is_the_global_legacy_stream(scene: str, case: int) -> None:
    """Case i draws what np.random.seed(1000 + i) then np.random.random() would."""
    cfg = CrowdConfig(scene=scene)
    saved = np.random.get_state()  # noqa: NPY002 - the legacy global stream is the subject
    try:
        np.random.seed(1000 + case)  # noqa: NPY002 - the legacy global stream is the subject
        expected = draw_people(cfg, np.random.random)
    finally:
        np.random.set_state(saved)  # noqa: NPY002 - the legacy global stream is the subject
    got = crowdnav_case(cfg, case)
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])


def test_a_draw_with_no_room_left_starts_again_on_the_same_stream() -> None:
    """20 people on the default circle jam on seed 94 (the earlier people leave the last
    no room): the draw starts again and places all 20 clear of each other, while a seed
    that needs no restart draws what one pass draws from the same numbers."""
    from envs.scenarios import crowd

    cfg = CrowdConfig(n_people=20)
    env = gym.make("vo_gym/Crowd-v1", n_people=20)
    env.reset(seed=94)  # raised before the restarts
    starts = env.unwrapped.world_state()["obstacle_positions"]
    assert len(starts) == 20
    gaps = np.hypot(*(starts[:, None] - starts[None]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= 2 * cfg.person_radius + cfg.discomfort_dist - 1e-9
    for seed in (0, 1, 2):  # no restart: one pass, the same numbers
        a = np.random.default_rng(seed)
        b = np.random.default_rng(seed)
        once = crowd._draw_once(cfg, a.random)
        assert isinstance(once, tuple)
        got = draw_people(cfg, b.random)
        np.testing.assert_array_equal(got[0], once[0])
        assert a.random() == b.random()  # the streams stand at the same place


def test_norms_are_numpys_linalg_norm_bit_for_bit() -> None:
    d = np.random.default_rng(3).uniform(-10, 10, (5000, 2))
    expected = np.array([np.linalg.norm(row) for row in d.tolist()])
    np.testing.assert_array_equal(norms(d), expected)


def test_case_reset_leaves_global_state_alone() -> None:
    env = gym.make("vo_gym/Crowd-v1")
    np.random.seed(7)  # noqa: NPY002 - the legacy global stream is the subject
    before = np.random.random()  # noqa: NPY002 - the legacy global stream is the subject
    np.random.seed(7)  # noqa: NPY002 - the legacy global stream is the subject
    env.reset(options={"case": 3})
    assert np.random.random() == before  # noqa: NPY002 - the legacy global stream is the subject


def test_circle_case_geometry() -> None:
    cfg = CrowdConfig(n_people=20)
    starts, goals = crowdnav_case(cfg, 5)
    np.testing.assert_array_equal(goals, -starts)
    radius = np.hypot(*starts.T)
    assert np.all(np.abs(radius - 4.0) <= math.sqrt(2) * 0.5 + 1e-12)
    agents = np.vstack(((0.0, -4.0), starts))
    gap = np.linalg.norm(agents[:, None] - agents[None], axis=-1)
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= 0.3 + 0.3 + 0.2


def test_square_case_sides() -> None:
    starts, goals = crowdnav_case(CrowdConfig(scene="square_crossing", n_people=10), 2)
    assert np.all(np.sign(starts[:, 0]) != np.sign(goals[:, 0]))
    assert np.all(np.abs(starts) <= 5.0) and np.all(np.abs(goals) <= 5.0)


def test_seeded_reset_is_reproducible_and_differs_from_cases() -> None:
    env = gym.make("vo_gym/Crowd-v1")
    a = env.unwrapped.world_state() if env.reset(seed=4) else None
    b = env.unwrapped.world_state() if env.reset(seed=4) else None
    np.testing.assert_array_equal(a["obstacle_positions"], b["obstacle_positions"])
    env.reset(options={"case": 4})
    c = env.unwrapped.world_state()
    assert not np.array_equal(a["obstacle_positions"], c["obstacle_positions"])


# ------------------------------------------------------------------ CrowdNav's rules


def _segment_gap_scalar(px, py, ex, ey, r):
    """CrowdNav's point-to-segment distance from the origin, written out by hand."""
    dx, dy = ex - px, ey - py
    if dx == 0 and dy == 0:
        return math.hypot(px, py) - r
    u = min(1.0, max(0.0, (-px * dx - py * dy) / (dx * dx + dy * dy)))
    return math.hypot(px + u * dx, py + u * dy) - r


def test_segment_gaps_match_scalar_reference() -> None:
    rng = np.random.default_rng(0)
    rel = rng.uniform(-3, 3, (200, 2))
    rel_v = rng.uniform(-2, 2, (200, 2))
    rel_v[:5] = 0.0
    radii = rng.uniform(0.2, 0.5, 200)
    got = segment_gaps(rel, rel_v, 0.25, radii, 0.3)
    for i in range(200):
        e = rel[i] + rel_v[i] * 0.25
        ref = _segment_gap_scalar(*rel[i], *e, radii[i] + 0.3)
        assert got[i] == pytest.approx(ref, abs=1e-12)


def test_crowdnav_straight_success_time_is_7_75_s() -> None:
    """8 m at 1 m/s: success when p + a·dt is within R = 0.3 m of the goal: step 31."""
    env = crowdnav_env("square_crossing", n_people=1)
    policy = planners.make("straight", env)
    results = [run_case(env, policy, i) for i in range(40)]
    successes = [r for r in results if r.outcome == "success"]
    assert successes
    assert all(r.time == 7.75 and r.steps == 31 for r in successes)


def test_crowdnav_timeout_at_time_limit_minus_one() -> None:
    env = crowdnav_env("circle_crossing", time_limit=2.0)
    env.reset(options={"case": 0})
    info = {}
    for k in range(1, 10):  # noqa: B007 - k is read after the loop
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    assert (k, truncated, terminated, info["outcome"]) == (5, True, False, "timeout")


def test_crowdnav_rules_are_kinematic() -> None:
    """The holonomic robot moves exactly by a·dt, through whatever it meets."""
    env = crowdnav_env("circle_crossing")
    env.reset(options={"case": 0})
    env.step(np.array((0.5, -0.25), np.float32))
    pos = env.unwrapped.world_state()["robot_position"]
    np.testing.assert_array_equal(pos, (0.0 + 0.5 * 0.25, -4.0 - 0.25 * 0.25))


def test_fidelity_first_cases() -> None:
    """CrowdNav's ORCA robot among invisible ORCA people, cases 0-29 of both scenes
    (the full 500 are the slow test below)."""
    circle = crowdnav_metrics(crowdnav_rollout("circle_crossing", "orca", range(30)), 25, 0.25)
    square = crowdnav_metrics(crowdnav_rollout("square_crossing", "orca", range(30)), 25, 0.25)
    assert (round(circle.success * 30), round(circle.collision * 30)) == (13, 17)
    assert (round(square.success * 30), round(square.collision * 30)) == (25, 5)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scene", "planner", "expected"),
    [
        ("circle_crossing", "orca", (0.426, 0.568, 0.006, 10.86)),
        ("square_crossing", "orca", (0.738, 0.258, 0.004, 9.12)),
        ("circle_crossing", "straight", (0.026, None, None, 7.75)),
        ("square_crossing", "straight", (0.206, None, None, None)),
    ],
)
def test_fidelity_crowdnav_published_figures(scene: str, planner: str, expected: tuple) -> None:
    row = crowdnav_metrics(crowdnav_rollout(scene, planner, range(500)), 25, 0.25)
    got = (row.success, row.collision, row.timeout, round(row.nav_time, 2))
    for g, e in zip(got, expected, strict=True):
        if e is not None:
            assert g == pytest.approx(e, abs=1e-9)


# ------------------------------------------------------------------ people


@pytest.mark.parametrize("visible", [False, True])
@pytest.mark.parametrize("n", [5, 20])
def test_shared_orca_simulation_equals_one_per_person(visible: bool, n: int) -> None:
    cfg = CrowdConfig(n_people=n, scene="square_crossing")
    starts, goals = crowdnav_case(cfg, 11)
    shared = OrcaCrowd(starts, goals, robot_visible=visible)
    literal = OrcaCrowd(starts, goals, robot_visible=visible, one_sim_per_person=True)
    for k in range(60):
        robot = ((0.0, -4.0 + 0.1 * k), (0.0, 0.4))
        shared.see_robot(*robot, 0.3)
        literal.see_robot(*robot, 0.3)
        shared.step(0.25)
        literal.step(0.25)
        np.testing.assert_array_equal(shared.velocities, literal.velocities)
        np.testing.assert_array_equal(shared.positions, literal.positions)


def test_orca_people_reach_goals_and_stop() -> None:
    starts, goals = crowdnav_case(CrowdConfig(), 0)
    people = OrcaCrowd(starts, goals)
    for _ in range(200):
        people.step(0.25)
    assert np.all(np.hypot(*(people.positions - goals).T) < 0.05)
    assert np.all(np.hypot(*people.velocities.T) < 0.05)
    assert np.all(np.hypot(*people.velocities.T) <= 1.0 + 1e-6)


def test_preferred_velocity_is_capped_at_one() -> None:
    pref = preferred_velocities(np.zeros((2, 2)), np.array(((3.0, 4.0), (0.3, 0.4))))
    np.testing.assert_allclose(pref, ((0.6, 0.8), (0.3, 0.4)))


def test_visible_people_avoid_a_standing_robot() -> None:
    people = OrcaCrowd([(0.0, 3.0)], [(0.0, -3.0)], robot_visible=True)
    gaps = []
    for _ in range(60):
        people.see_robot((0.0, 0.0), (0.0, 0.0), 0.3)
        people.step(0.25)
        gaps.append(float(np.hypot(*people.positions[0])) - 0.6)
    assert min(gaps) > 0.0


def test_social_force_pairwise_loop_agrees() -> None:
    rng = np.random.default_rng(1)
    starts = rng.uniform(-2, 2, (6, 2))
    people = SocialForceCrowd(starts, -starts, robot_visible=True)
    people.see_robot((0.1, 0.2), (0.3, 0.0), 0.3)
    vel = rng.uniform(-1, 1, (6, 2))
    got = people.forces(starts, vel)
    m, tau, a, b, k, kappa = 80.0, 0.5, 2000.0, 0.08, 1.2e5, 2.4e5
    others = [(starts[j], vel[j], 0.3) for j in range(6)] + [((0.1, 0.2), (0.3, 0.0), 0.3)]
    for i in range(6):
        e = -starts[i] - starts[i]
        dist = np.hypot(*e)
        f = m * (min(1.0, dist / 0.5) * e / dist - vel[i]) / tau
        for j, (pj, vj, rj) in enumerate(others):
            if j == i:
                continue
            diff = starts[i] - np.asarray(pj)
            d = np.hypot(*diff)
            n = diff / d
            t = np.array((-n[1], n[0]))
            over = 0.3 + rj - d
            f = f + (a * math.exp(over / b) + k * max(over, 0.0)) * n
            f = f + kappa * max(over, 0.0) * float((np.asarray(vj) - vel[i]) @ t) * t
        np.testing.assert_allclose(got[i], f, rtol=1e-9, atol=1e-9)


def test_social_force_people_cross_without_overlap() -> None:
    people = SocialForceCrowd([(-3.0, 0.0), (3.0, 0.05)], [(3.0, 0.0), (-3.0, 0.05)])
    closest = np.inf
    for _ in range(60):
        people.step(0.25)
        closest = min(closest, float(np.hypot(*(people.positions[0] - people.positions[1]))))
    assert closest > 0.6 - 0.05  # at most a slight body compression
    assert np.all(np.hypot(*(people.positions - people.goals).T) < 0.3)


# ------------------------------------------------------------------ env and metrics


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"rules": "crowdnav", "robot_model": "holonomic"},
        {"people": "social_force", "robot_visible": True, "scene": "square_crossing"},
        {"n_people": 20},
    ],
)
def test_env_checkers(overrides: dict) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("vo_gym/Crowd-v1", **overrides)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert info["danger"] is False
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(info["danger"], bool) and "min_gap" in info
        if terminated or truncated:
            break
    assert info["outcome"] in ("success", "collision", "timeout")


def test_bad_config_names_the_field() -> None:
    with pytest.raises(ValueError, match="n_people"):
        gym.make("vo_gym/Crowd-v1", n_people=30)
    with pytest.raises(ValueError, match="rules"):
        gym.make("vo_gym/Crowd-v1", rules="cadrl")


def test_metrics_as_crowdnavs_explorer() -> None:
    results = [
        CaseResult(0, "success", 10.0, 40, 4),
        CaseResult(1, "collision", 5.0, 20, 2),
        CaseResult(2, "timeout", 24.25, 97, 0),
        CaseResult(3, "success", 12.0, 48, 0),
    ]
    row = crowdnav_metrics(results, 25.0, 0.25)
    assert (row.success, row.collision, row.timeout) == (0.5, 0.25, 0.25)
    assert row.nav_time == 11.0
    assert row.discomfort == pytest.approx(6 / ((10 + 5 + 25 + 12) / 0.25))


def test_run_crowdnav_gives_the_same_rows_on_two_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Cases split into chunks over worker processes give the serial run's rows exactly."""
    import vo_gym.experiments.crowdnav as crowdnav_module

    monkeypatch.setattr(crowdnav_module, "_CHUNK", 4)  # 6 cases: chunks of 4 and 2
    kwargs = {"planners": ["orca", "vo"], "scenes": ["circle_crossing"], "cases": 6}
    assert run_crowdnav(**kwargs, n_jobs=2) == run_crowdnav(**kwargs)
    with pytest.raises(ValueError, match="make_policy needs n_jobs=1"):
        run_crowdnav(**kwargs, n_jobs=2, make_policy=lambda name, env: None)


def test_run_crowdnav_table() -> None:
    rows = run_crowdnav(planners=["straight"], scenes=["square_crossing"], cases=3)
    table = format_crowdnav_table(rows)
    assert "straight (CrowdNav)" in table and "square_crossing" in table
    other = format_crowdnav_table(rows, published=False)  # e.g. visible people
    assert "CrowdNav" not in other and "sarl" not in other and "square_crossing" in other
    # under variants, a row is compared with CrowdNav's only if it is that planner unchanged
    rows = [replace(rows[0], planner="straight"), replace(rows[0], planner="orca")]
    variants = [
        PlannerVariant("straight", "straight"),
        PlannerVariant("orca", "vo-mpc", (("tracker", {"forecast": "orca"}),)),
    ]
    table = format_crowdnav_table(rows, variants=variants)
    assert "straight (CrowdNav)" in table and "orca (CrowdNav)" not in table
    # a SARL row is followed by the paper's row once, not also by a "(CrowdNav)" copy
    table = format_crowdnav_table([replace(rows[0], scene="circle_crossing", planner="sarl")])
    assert "sarl (CrowdNav)" not in table and table.count("sarl (paper)") == 1


def test_variants_run_under_their_labels_with_their_options(tmp_path) -> None:
    from vo_gym.experiments.crowdnav import case_rows, load_variants

    path = tmp_path / "variants.toml"
    path.write_text(
        '[[variants]]\nlabel = "vo"\nplanner = "vo"\n\n'
        '[[variants]]\nlabel = "vo-tau1"\nplanner = "vo"\noptions = { tau = 1.0 }\n'
    )
    variants = load_variants(str(path))
    assert [v.label for v in variants] == ["vo", "vo-tau1"]
    assert dict(variants[1].options) == {"tau": 1.0}
    seen: list[tuple[str, str, int]] = []
    rows = run_crowdnav(
        planners=variants, scenes=["circle_crossing"], cases=2,
        on_cases=lambda s, p, rs: seen.append((s, p, len(rs))),
    )  # fmt: skip
    assert [r.planner for r in rows] == ["vo", "vo-tau1"]
    assert seen == [("circle_crossing", "vo", 2), ("circle_crossing", "vo-tau1", 2)]
    env = crowdnav_env("circle_crossing")
    assert variants[1].make(env).config.tau == 1.0
    env.close()
    flat = case_rows("circle_crossing", "x", [CaseResult(0, "success", 9.0, 36, 1, (("a", 2),))])
    assert flat == [
        {"scene": "circle_crossing", "planner": "x", "case": 0, "outcome": "success",
         "time": 9.0, "steps": 36, "danger_steps": 1, "counter:a": 2}
    ]  # fmt: skip
    path.write_text('[[variants]]\nlabel = "a"\nplanner = "vo"\n\n[[variants]]\nlabel = "a"\n'
                    'planner = "vo-mpc"\n')  # fmt: skip
    with pytest.raises(ValueError, match="distinct labels"):
        load_variants(str(path))


def test_crowds_guide_block_is_rendered_from_the_shipped_results() -> None:
    """docs/guide/crowds.md's CrowdNav block is exactly what docs/scripts/crowd_tables.py renders
    from docs/results/crowdnav/ (nobody types a measured number twice)."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "crowd_tables", root / "docs/scripts/crowd_tables.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    readme = (root / "docs/guide/crowds.md").read_text()
    for name in module.BLOCKS:
        assert module.readme_block(readme, name) == module.render(name)
    # the rows are the per-case file's: its success counts give the table's rates
    rows = read_case_rows(str(root / "docs/results/crowdnav/crowdnav_cases.csv"))
    assert {r["planner"] for r in rows} >= {"vo", "vo-mpc"}
    for scene in ("circle_crossing", "square_crossing"):
        mine = [r for r in rows if r["scene"] == scene and r["planner"] == "vo-mpc"]
        assert len(mine) == 500
        share = sum(r["outcome"] == "success" for r in mine) / 500
        assert (
            f"| {scene.removesuffix('_crossing')} | vo-mpc | 500 | {share:.3f} |" in module.render()
        )
