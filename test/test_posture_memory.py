"""reach_rl_ros.learners.posture_memory: the visited posture nearest the start per cell of the
hand's place, its hand model and plan, and its lead to a planned or remembered posture."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent
from reach_rl_ros.learners.led_trial import coach_lead, led_trial
from reach_rl_ros.learners.posture_memory import (
    PLAN_AIM,
    HandModel,
    PostureMemory,
    nearest_into_ball,
)
from reach_rl_ros.learners.target_field import TargetBox

BOX = TargetBox(np.zeros(3), np.ones(3))
REFERENCE = np.zeros(2)


def memory(**changes: float) -> PostureMemory:
    values = {"cell": 0.1, "radius": 0.2, "touch_share": 0.5, "step_length": 1.0, **changes}
    return PostureMemory(BOX.low, BOX.high, values["cell"], 2, REFERENCE, values["radius"],
                         values["touch_share"], values["step_length"])


def test_a_cell_keeps_the_posture_nearest_the_reference() -> None:
    m = memory()
    hand = np.array([[0.55, 0.55, 0.55]])
    m.observe(np.array([[3.0, 4.0]]), hand)  # 5 from the reference
    m.observe(np.array([[6.0, 8.0]]), hand + 0.01)  # same cell, farther: not kept
    assert m.remembered == 1
    assert np.allclose(m.touching(hand[0]), [3.0, 4.0])
    m.observe(np.array([[0.0, 2.0]]), hand - 0.01)  # same cell, nearer: replaces
    assert m.remembered == 1
    assert np.allclose(m.touching(hand[0]), [0.0, 2.0])
    m.observe(np.array([[1.0, 1.0]]), np.array([[0.15, 0.15, 0.15]]))  # another cell
    assert m.remembered == 2


def test_another_reference_changes_which_posture_leads_not_what_is_kept() -> None:
    m = memory()
    m.observe(np.array([[5.0, 0.0], [2.0, 0.0]]),
              np.array([[0.50, 0.5, 0.5], [0.61, 0.5, 0.5]]))  # two cells
    target = np.array([0.555, 0.5, 0.5])
    assert np.allclose(m.touching(target), [2.0, 0.0])
    m.set_reference(np.array([6.0, 0.0]))
    assert np.allclose(m.touching(target), [5.0, 0.0]) and m.remembered == 2


def test_touching_is_the_nearest_to_the_reference_within_reach() -> None:
    m = memory()  # reach 0.1 m
    m.observe(np.array([[5.0, 0.0], [2.0, 0.0], [1.0, 0.0]]),
              np.array([[0.50, 0.5, 0.5], [0.58, 0.5, 0.5], [0.75, 0.5, 0.5]]))
    assert np.allclose(m.touching(np.array([0.52, 0.5, 0.5])), [2.0, 0.0])  # not [1, 0]: 0.23 away
    assert np.allclose(m.touching(np.array([0.70, 0.5, 0.5])), [1.0, 0.0])
    assert m.touching(np.array([0.2, 0.2, 0.2])) is None  # nothing remembered near
    assert m.touching(np.array([5.0, 5.0, 5.0])) is None  # outside the box


def test_hands_outside_the_box_and_non_finite_postures_are_not_kept() -> None:
    m = memory()
    m.observe(np.array([[1.0, 1.0], [np.nan, 0.0]]),
              np.array([[1.5, 0.5, 0.5], [0.5, 0.5, 0.5]]))
    assert m.remembered == 0


def test_memory_is_fixed_by_the_box_and_the_cell() -> None:
    m = memory()
    before = m.memory_bytes
    rng = np.random.default_rng(0)
    m.observe(rng.uniform(0, 10, (5000, 2)), rng.uniform(0, 1, (5000, 3)))
    assert m.memory_bytes == before == 1000 * (2 + 3 + 1) * 8  # 10 x 10 x 10 cells
    assert 0 < m.remembered <= 1000


def test_the_ways_step_straight_to_the_remembered_posture() -> None:
    m = memory(step_length=1.0)  # no plan_within: the remembered touching posture only
    m.observe(np.array([[3.0, 4.0]]), np.array([[0.5, 0.5, 0.5]]))
    target = np.array([0.52, 0.5, 0.5])
    assert m.knows(target) and not m.knows(np.array([0.1, 0.1, 0.1]))
    assert m.ways(np.array([0.1, 0.1, 0.1])) == [] and m.planned(target) is None
    (way,) = m.ways(target)
    assert way.knows(target)
    assert np.allclose(way.step_units(np.zeros(2), target), [0.6, 0.8])  # the step length
    assert np.allclose(way.step_units(np.array([3.0, 3.5]), target), [0.0, 0.5])  # what is left


def _cubic(postures: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A hand cubic in a 2-parameter posture, and its jacobians (n, 3, 2)."""
    x, y = postures[:, 0], postures[:, 1]
    hands = np.column_stack([x**3 - y, x * y, 0.5 + y**2])
    jacobians = np.stack([np.column_stack([3 * x**2, -np.ones_like(x)]),
                          np.column_stack([y, x]),
                          np.column_stack([np.zeros_like(x), 2 * y])], axis=1)
    return hands, jacobians


def test_the_hand_model_recovers_a_polynomial_hand_and_its_jacobian() -> None:
    rng = np.random.default_rng(3)
    postures = rng.uniform(-1.0, 2.0, (300, 2)) * 100.0  # units far from 1: scaled inside
    hands, _ = _cubic(postures / 100.0)
    model = HandModel.fit(postures, hands, 5)
    assert model is not None and model.powers.sum(axis=1).max() == 5
    away = np.array([[250.0, -150.0], [30.0, 40.0]])  # one beyond every posture fitted
    want, slopes = _cubic(away / 100.0)
    for posture, hand, slope in zip(away, want, slopes):
        jacobian, modelled = model.at(posture)
        assert np.allclose(modelled, hand, atol=1e-6)
        assert np.allclose(jacobian, slope / 100.0, atol=1e-8)


def test_the_hand_model_lowers_its_degree_for_few_postures_and_needs_some() -> None:
    rng = np.random.default_rng(4)
    postures = rng.uniform(-1.0, 1.0, (30, 2))
    hands, _ = _cubic(postures)
    model = HandModel.fit(postures, hands, 5)  # 21 terms need 42: degree 4 has 15
    assert model is not None and model.powers.sum(axis=1).max() == 4
    assert HandModel.fit(postures[:5], hands[:5], 5) is None  # 3 linear terms need 6


def test_the_memory_refits_its_hand_model_after_it_remembers_more() -> None:
    m, jacobian = _linear_arm_memory(plan=True)
    model = m.hand_model()
    assert model is not None and m.hand_model() is model
    m.observe(np.array([[9.5, 9.5]]), np.array([[9.5, 9.5]]) @ jacobian.T)
    assert m.hand_model() is not model


def test_nearest_into_ball_is_the_nearest_change_that_reaches_the_ball() -> None:
    """Against a brute-force search: the change nearest ``toward`` whose modelled hand lies
    within the radius of the goal (on its boundary when ``toward`` itself misses)."""
    jacobian = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, 0.0]])
    offset, toward, radius = np.array([2.0, 1.0, 0.0]), np.zeros(2), 0.5
    change = nearest_into_ball(jacobian, offset, toward, radius)
    assert np.linalg.norm(jacobian @ change - offset) == pytest.approx(radius, abs=1e-6)
    grid = np.stack(np.meshgrid(np.linspace(-1, 4, 501), np.linspace(-1, 4, 501)),
                    axis=-1).reshape(-1, 2)
    inside = np.linalg.norm(grid @ jacobian.T - offset, axis=1) <= radius
    best = np.min(np.linalg.norm(grid[inside] - toward, axis=1))
    assert np.linalg.norm(change - toward) == pytest.approx(best, abs=0.02)
    assert np.array_equal(nearest_into_ball(jacobian, offset, np.array([2.0, 2.0]), radius),
                          [2.0, 2.0])  # already there: no change from toward


def _linear_arm_memory(plan: bool) -> tuple[PostureMemory, np.ndarray]:
    """A memory of a 2-parameter 'arm' whose hand is affine in its posture, that has seen
    postures only far from the reference (the start, at the origin)."""
    jacobian = np.array([[0.1, 0.0], [0.0, 0.1], [0.05, 0.05]])
    m = PostureMemory(np.zeros(3), np.ones(3), 0.025, 2, np.zeros(2), 0.1, 1.0, 1.0,
                      plan_within=(np.zeros(2), np.full(2, 10.0)) if plan else None)
    grid = np.stack(np.meshgrid(np.linspace(4, 8, 41), np.linspace(4, 8, 41)),
                    axis=-1).reshape(-1, 2)
    m.observe(grid, grid @ jacobian.T)
    return m, jacobian


def test_the_plan_goes_nearer_the_start_than_any_remembered_touching_posture() -> None:
    """The remembered touching posture nearest the start is as near as the postures seen go;
    the hand model, fitted to them, plans one nearer the start whose hand is within
    PLAN_AIM of the radius; the ways lead there first, then to the remembered one."""
    m, jacobian = _linear_arm_memory(plan=True)
    target = np.array([3.6, 3.6]) @ jacobian.T  # a posture never seen
    remembered = m.touching(target)
    planned = m.planned(target)
    assert remembered is not None and planned is not None
    assert np.linalg.norm(planned) < np.linalg.norm(remembered) - 1.0
    assert np.linalg.norm(planned @ jacobian.T - target) <= PLAN_AIM * 0.1 + 1e-6
    exact = np.linalg.norm(np.array([3.6, 3.6])) - PLAN_AIM * 0.1 / np.linalg.norm(
        jacobian @ np.ones(2) / np.sqrt(2))  # along the diagonal: the nearest such posture
    assert np.linalg.norm(planned) == pytest.approx(exact, abs=0.05)
    first, then = m.ways(target)
    assert np.allclose(first.posture, planned) and np.allclose(then.posture, remembered)
    assert [w.posture.tolist() for w in m.ways(target)] == [first.posture.tolist(),
                                                           then.posture.tolist()]
    unplanned, _ = _linear_arm_memory(plan=False)
    assert unplanned.planned(target) is None and len(unplanned.ways(target)) == 1


def test_the_plan_reaches_a_target_no_remembered_posture_touched_only_if_near() -> None:
    m, jacobian = _linear_arm_memory(plan=True)
    near = np.array([2.9, 4.0]) @ jacobian.T  # beyond the radius (0.1) of every hand seen
    assert m.touching(near) is None and m.knows(near)
    planned = m.planned(near)
    assert np.linalg.norm(planned @ jacobian.T - near) <= PLAN_AIM * 0.1 + 1e-6
    assert len(m.ways(near)) == 1
    far = np.array([1.0, 1.0]) @ jacobian.T  # more than PLAN_FROM_WITHIN radii away
    assert not m.knows(far) and m.planned(far) is None
    m.set_plan_within(None)
    assert not m.knows(near)


def test_the_plan_keeps_to_the_postures_the_arm_can_take() -> None:
    """With the arm's feasible, the plan is its last posture that the arm can take on a
    straight line from the start, each posture of the line checked from the one before;
    none such: no plan."""
    m, jacobian = _linear_arm_memory(plan=True)
    target = np.array([4.5, 3.0]) @ jacobian.T
    free = m.planned(target)
    asked: list[tuple[np.ndarray, np.ndarray]] = []

    def above(postures: np.ndarray, origins: np.ndarray) -> np.ndarray:
        asked.append((postures, origins))
        return postures[:, 1] >= 0.7 * postures[:, 0]

    assert free is not None and not above(free[None], free[None])[0]
    m.set_feasible(above)
    kept = m.planned(target)
    assert kept is not None and above(kept[None], kept[None])[0]
    assert np.linalg.norm(kept) > np.linalg.norm(free)  # an earlier posture of the plan
    line, origins = asked[-2]
    assert np.allclose(line[-1], kept) and np.allclose(origins[0], REFERENCE)
    assert np.allclose(origins[1:], line[:-1])
    assert np.all(np.diff(np.linalg.norm(line, axis=1)) <= 1.0 + 1e-9)  # a step length
    m.set_feasible(lambda postures, _origins: np.zeros(len(postures), dtype=bool))
    assert m.planned(target) is None and not m.knows(target)  # none touched it either


@pytest.mark.parametrize("changes", [{"cell": 0.0}, {"cell": np.nan}, {"touch_share": 0.0},
                                     {"touch_share": 1.5}])
def test_bad_settings_are_refused(changes: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        memory(**changes)


def test_a_remembered_touching_posture_leads_the_first_trial_to_the_target() -> None:
    """On the paper arm: a memory that saw the hand at the target leads the learner's first
    trial there (a learner from zero would walk at random), as a coach would."""
    config = ExperimentConfig(env="paper-arm").with_overrides({"path_limit.initial": 200})
    env = make_env(config)
    goal = np.array([6000.0, 3000.0, 6000.0, 3000.0])
    target = env.hand(goal[None])[0]
    env.target = target
    box = TargetBox(np.full(3, -2.1), np.full(3, 2.1))
    step = config.action.step_length
    m = PostureMemory(box.low, box.high, 0.25 * env.radius, 4, env.start, env.radius, 0.6, step)
    m.observe(goal[None], target[None])
    agent = ReachingAgent(0, 4, config.kernels, action=config.action,
                          learning=config.learning, reward=config.reward,
                          path_limit=config.path_limit, low=env.low, high=env.high,
                          touch_distance=env.radius)
    (way,) = m.ways(target)
    led = led_trial(agent, env, coach_lead(way, target, env, 0.05 * step), CoachRule())
    assert led.result.reached
    straight = np.linalg.norm(goal - env.start) / step
    assert led.coached_steps >= 1 and led.result.steps <= straight + 3
