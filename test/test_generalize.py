"""reach_rl_ros.experiments.generalize and `reach-rl generalize`: held-out targets after a
few trained ones, on the paper arm (small, so that the test stays quick)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.cli import main
from reach_rl_ros.config import (
    ConfigError,
    ExperimentConfig,
    GeneralizeConfig,
    KernelConfig,
)
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.experiments.generalize import (
    aim,
    by_familiarity,
    learners,
    posture_memory,
    reachable_hands,
    remembered_rows,
    run_seed,
    summarise,
    target_box,
    where_unknown,
)
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.led_trial import coach_lead, led_trial, slide_step
from reach_rl_ros.learners.target_field import TargetBox, TargetField

CONFIG = ExperimentConfig(env="paper-arm").with_overrides({"path_limit.initial": 200})
SMALL = GeneralizeConfig(train_targets=2, trials_per_target=2, test_targets=2, test_trials=2,
                         field=KernelConfig(count=5000, diameter_min=4000.0,
                                            diameter_max=7000.0))


def test_a_run_is_the_seeds_and_held_out_targets_keep_nothing(monkeypatch) -> None:
    kept = []
    original = TargetField.keep
    monkeypatch.setattr(TargetField, "keep",
                        lambda self, sliced: kept.append(sliced) or original(self, sliced))
    first, again, other = (run_seed(CONFIG, SMALL, seed) for seed in (3, 3, 4))
    # only training targets go back into the field: held-out ones do not teach each other
    assert len(kept) == 3 * SMALL.train_targets
    assert first == again
    assert run_seed(CONFIG, SMALL, 3, target_box(make_env(CONFIG))) == first  # box given once
    assert first["test"] != other["test"] and first["train_targets"] != other["train_targets"]
    assert first["train_trials"] == 4
    held_out = [row["target"] for row in first["test"]]
    assert not any(t in first["train_targets"] for t in held_out)
    for row in first["test"]:
        assert row["optimal_steps"] > 0 and row["field_kernels"] > 0
        for learner in ("field", "per_target"):
            assert len(row[learner]["steps"]) == SMALL.test_trials
    summary = summarise([first])
    assert summary["held_out_targets"] == 2
    assert 0.0 <= summary["first_trial_success"] <= 1.0


def test_the_fields_memory_of_postures_leads_where_it_knows_a_touching_one() -> None:
    """field_remembered: the postures the field visited in training (and only those: a
    held-out target adds none) lead a held-out target's first trial where one of them
    touched it; elsewhere the field goes alone from the start."""
    gen = dataclasses.replace(SMALL, trials_per_target=6, test_targets=4)
    run = run_seed(CONFIG, gen, 3)
    assert run["remembered_cells"] > 1  # more than the start
    fewer = run_seed(CONFIG, dataclasses.replace(gen, test_targets=1), 3)
    assert fewer["remembered_cells"] == run["remembered_cells"]
    assert fewer["posture_memory_bytes"] == run["posture_memory_bytes"]
    for row in run["test"]:
        led = row["field_remembered"]
        assert len(led["steps"]) == gen.test_trials
        assert (led["first_coached_steps"] > 0) == led["remembered"]
        if not led["remembered"]:  # the field alone: the same slice and stream
            assert {k: led[k] for k in row["field"]} == row["field"]
    assert any(row["field_remembered"]["remembered"] for row in run["test"])
    # a memory that knows nothing leaves the target to the field alone
    env = make_env(CONFIG)
    row = run["test"][0]
    aim(env, np.array(row["target"]))
    empty = posture_memory(CONFIG, gen, env, target_box(env))
    def no_agent() -> object:
        raise AssertionError("no slice is needed where the memory knows nothing")

    alone = remembered_rows(row, empty, no_agent, env, CONFIG, gen, row["optimal_steps"])
    assert alone == {**row["field"], "first_coached_steps": 0, "first_handed_over": False,
                     "remembered": False}
    summary = summarise([run], "field_remembered")
    share = np.mean([row["field_remembered"]["remembered"] for row in run["test"]])
    assert summary["remembered_share"] == share


def test_the_memory_plans_with_the_arms_check_of_its_postures_unless_told_not_to() -> None:
    """generalize's memory plans within the environment's box and, on the robot arm, with its
    feasible (the joint limits); memory_feasibility false or the paper arm (no limits):
    without; memory_plans false: no plan."""
    arm = ExperimentConfig(env="armar3")
    env = make_env(arm)
    box = TargetBox(np.full(3, -1.0), np.full(3, 1.0))  # any box: no IK sweep for the test
    memory = posture_memory(arm, SMALL, env, box)
    assert memory.feasible is not None and memory.feasible == env.feasible
    assert memory.plan_within is not None and np.array_equal(memory.plan_within[0], env.low)
    off = posture_memory(arm, dataclasses.replace(SMALL, memory_feasibility=False), env, box)
    assert off.feasible is None and off.plan_within is not None
    unplanned = posture_memory(arm, dataclasses.replace(SMALL, memory_plans=False), env, box)
    assert unplanned.plan_within is None
    paper = make_env(CONFIG)
    assert posture_memory(CONFIG, SMALL, paper, target_box(paper)).feasible is None
    for flag in ("memory_plans", "memory_feasibility"):
        with pytest.raises(ConfigError, match=flag):
            GeneralizeConfig(**{flag: "yes"})


def test_the_memorys_lead_slides_where_it_knows_the_limits_and_leads_on_after_refusals(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """remembered_rows builds the memory's lead with LEAD_SLIDES slides where the memory has
    the arm's feasible (none without), and its trial goes on leading after LEAD_REFUSALS
    refused steps either way."""
    from reach_rl_ros.experiments import generalize
    from reach_rl_ros.learners.posture_memory import LEAD_REFUSALS, LEAD_SLIDES, PostureGoal

    seen: dict[str, list[int]] = {"slides": [], "refusals": []}

    def lead(*args: object, slides: int = 0) -> object:
        seen["slides"].append(slides)
        return lambda state: None

    def rows(agent: object, env: object, lead: object, trials: int, optimal: float,
             refusals: int = 0) -> dict:
        seen["refusals"].append(refusals)
        return {}

    monkeypatch.setattr(generalize, "coach_lead", lead)
    monkeypatch.setattr(generalize, "coached_rows", rows)

    class Memory:
        def __init__(self, feasible: object) -> None:
            self.feasible = feasible

        def knows(self, target: np.ndarray) -> bool:
            return True

        def ways(self, target: np.ndarray) -> list[PostureGoal]:
            return [PostureGoal(np.zeros(4), 400.0)]

        def touching(self, target: np.ndarray) -> None:
            return None

    class Sliced:
        agent = None

    env = make_env(CONFIG)
    for feasible in (lambda states, origins: np.ones(len(states), dtype=bool), None):
        remembered_rows({}, Memory(feasible), Sliced, env, CONFIG, SMALL, 10.0)
    assert seen == {"slides": [LEAD_SLIDES, 0], "refusals": [LEAD_REFUSALS] * 2}
    assert LEAD_SLIDES > 0 and LEAD_REFUSALS > 0


def test_targets_are_reachable_and_away_from_the_start() -> None:
    env = make_env(CONFIG)
    hands = reachable_hands(env, 200, np.random.default_rng(0), min_start_distance=0.5)
    start = env.hand(np.asarray(env.start, dtype=float)[None])[0]
    assert hands.shape == (200, 3)
    assert np.all(np.linalg.norm(hands - start, axis=1) >= 0.5)
    close = reachable_hands(env, 200, np.random.default_rng(0), min_start_distance=0.0)
    assert np.all(np.linalg.norm(close - start, axis=1) > env.radius)  # none touched at once
    assert np.all(np.linalg.norm(hands, axis=1) <= 2.0 + 1e-9)  # the arm's two unit segments


def test_the_command_writes_the_contract_summary_and_the_figure(tmp_path: Path) -> None:
    out, figure = tmp_path / "g.json", tmp_path / "g.png"
    code = main(["generalize", "--env", "paper-arm", "--seeds", "2", "--train-targets", "2",
                 "--trials-per-target", "2", "--test-targets", "2", "--test-trials", "1",
                 "--field-kernels", "5000", "--jobs", "1", "--quiet",
                 "--set", "path_limit.initial=200", "--no-memory-feasibility",
                 "--out", str(out), "--plot", str(figure),
                 "--plot-learner", "field_remembered"])
    assert code == 0
    written = json.loads(out.read_text())
    assert written["config"]["generalize"]["memory_feasibility"] is False
    summary = written["summary"]
    for key in ("first_trial_success", "first_trial_steps_over_optimal", "test_success",
                "train_trials_total", "memory_bytes"):
        assert key in summary, key
    assert summary["train_trials_total"] == 4 and summary["seeds"] == 2
    assert summary["memory_bytes"] == 5000 * (7 + 1 + 8) * 8
    assert summary["per_target"]["held_out_targets"] == 4
    assert figure.stat().st_size > 10_000
    assert main(["generalize", "--env", "paper-arm", "--seeds", "0"]) == 2
    # a learner the run writes no rows of is refused before the run (the coach is the robot's)
    for learner in ("coach_alone", "nearest_trained", "fieldd"):
        assert main(["generalize", "--env", "paper-arm", "--plot", str(figure),
                     "--plot-learner", learner]) == 2


def test_the_learners_of_a_run_are_the_rows_it_writes() -> None:
    run = run_seed(CONFIG, dataclasses.replace(SMALL, test_targets=1), 3)
    [row] = run["test"]
    written = {key for key, value in row.items()
               if isinstance(value, dict) and "first_reached" in value}
    assert set(learners(CONFIG, SMALL)) == written
    robot = ExperimentConfig(env="armar3")
    assert {"coach_alone", "remembered_else_coached"} <= set(learners(robot, SMALL))
    asked = dataclasses.replace(SMALL, nearest_trained=True)
    assert learners(CONFIG, asked)[-1] == "nearest_trained"


def test_the_coach_alone_walks_to_the_natural_posture_on_the_robot_arm() -> None:
    """On ARMAR-III the natural-posture coach alone reaches the demo's target in a few more
    steps than the shortest path (it steps straight in kernel units toward a posture that
    is not the nearest touching one); on the paper arm there is no such coach."""
    from reach_rl_ros.experiments.generalize import coach_alone, optimal_steps

    assert coach_alone(make_env(CONFIG), CONFIG, SMALL, np.zeros(3)) is None
    robot = ExperimentConfig(env="armar3")
    env = make_env(robot)
    result = coach_alone(env, robot, SMALL, np.asarray(env.target))
    assert result is not None and result.reached
    assert optimal_steps(env, robot) <= result.steps <= 3 * optimal_steps(env, robot)
    far = np.array([3.0, 0.0, 1.4])  # 2.4 m from the shoulder
    unreachable = coach_alone(env, robot, SMALL, far)
    assert unreachable is not None and not unreachable.reached


def _paper_agent(config: ExperimentConfig = CONFIG) -> tuple[ReachingAgent, Environment]:
    """A small learner from zero on the paper arm."""
    env = make_env(config)
    agent = ReachingAgent((5, 1), env.dims, KernelConfig(count=2000),
                          config.action, config.learning, config.reward, config.path_limit,
                          env.low, env.high, touch_distance=env.radius)
    return agent, env


def test_where_the_coach_stops_the_learner_goes_on_in_the_same_trial() -> None:
    """led_trial: the coach's steps while it has one, then the learner's own to the limit
    (or the touch); a refused coached step (the box's border) or max_coached hands over too,
    and the next trials are ordinary ones."""
    agent, env = _paper_agent()
    calls = []

    def three(state: np.ndarray) -> np.ndarray | None:
        calls.append(state)
        return np.array([0.0, 0.0, 0.0, 300.0]) if len(calls) <= 3 else None

    led = led_trial(agent, env, three, CoachRule())
    assert led.coached_steps == 3 and len(calls) == 4  # not asked again once it stopped
    assert led.handed_over and led.result.steps > 3
    assert led.result.reached or led.result.steps == CONFIG.path_limit.initial
    assert not agent.in_trial
    later = run_trials(agent, env, 1)[0]
    assert later.trial == 2 and later.phase == "train"

    agent, env = _paper_agent()
    outward = led_trial(agent, env, lambda s: np.array([-400.0, 0.0, 0.0, 0.0]), CoachRule())
    start = np.asarray(env.start, dtype=float)
    assert outward.handed_over  # it led into the border at low[0] = 0 and was refused there
    assert outward.coached_steps <= int(start[0] / (400.0 * CONFIG.action.smoothing)) + 2
    agent, env = _paper_agent()
    bounded = led_trial(agent, env, lambda s: np.array([0.0, 0.0, 50.0, -50.0]), CoachRule(),
                        max_coached=5)
    assert bounded.coached_steps == 5 and bounded.handed_over


class _Teacher:
    def __init__(self, known: bool, step: np.ndarray) -> None:
        self.known, self.step = known, step

    def knows(self, target: np.ndarray) -> bool:
        return self.known

    def step_units(self, state_units: np.ndarray, target: np.ndarray) -> np.ndarray:
        return self.step


def test_the_coach_cannot_lead_unknown_arrived_or_refused() -> None:
    env = make_env(CONFIG)
    state = np.full(4, 5000.0)
    step = np.array([400.0, 0.0, 0.0, 0.0])
    assert np.allclose(coach_lead(_Teacher(True, step), np.zeros(3), env, 20.0)(state), step)
    assert coach_lead(_Teacher(False, step), np.zeros(3), env, 20.0)(state) is None
    assert coach_lead(_Teacher(True, step / 40), np.zeros(3), env, 20.0)(state) is None
    at_border = np.array([env.high[0], 5000.0, 5000.0, 5000.0])
    assert coach_lead(_Teacher(True, step), np.zeros(3), env, 20.0)(at_border) is None
    robot = make_env(ExperimentConfig(env="armar3"))
    robot.feasible = lambda states, origins=None: np.zeros(len(states), dtype=bool)
    assert coach_lead(_Teacher(True, step), np.zeros(3), robot, 20.0)(state) is None


def test_a_lead_goes_on_with_its_fallback_where_its_teacher_cannot() -> None:
    """Arrived (a step too short), refused or knowing nothing, the first teacher gives way to
    the next that knows the target, for the rest of the trial; the last one's end ends the
    lead. Without fallbacks the lead stays as it was (it asks its one teacher again)."""
    env = make_env(CONFIG)
    state = np.full(4, 5000.0)
    step, other = np.array([400.0, 0.0, 0.0, 0.0]), np.array([0.0, 400.0, 0.0, 0.0])
    arrived = _Teacher(True, step / 40)
    lead = coach_lead(arrived, np.zeros(3), env, 20.0, [_Teacher(False, step),
                                                         _Teacher(True, other)])
    assert np.allclose(lead(state), other)
    arrived.step = step  # the first teacher could lead again: the lead stays with the second
    assert np.allclose(lead(state), other)
    assert coach_lead(_Teacher(False, step), np.zeros(3), env, 20.0,
                      [_Teacher(True, other)])(state) is not None
    ended = coach_lead(_Teacher(True, step / 40), np.zeros(3), env, 20.0,
                       [_Teacher(True, other / 40)])
    assert ended(state) is None
    robot = make_env(ExperimentConfig(env="armar3"))
    robot.feasible = lambda states, origins=None: states[:, 0] <= 5000.0  # x may not grow
    refused = coach_lead(_Teacher(True, step), np.zeros(3), robot, 20.0,
                         [_Teacher(True, other)])
    assert np.allclose(refused(state), other)
    alone = _Teacher(True, step / 40)
    single = coach_lead(alone, np.zeros(3), env, 20.0)
    assert single(state) is None
    alone.step = step
    assert np.allclose(single(state), step)


def test_a_refused_lead_slides_along_the_limit_as_often_as_allowed() -> None:
    """Where the arm refuses the teacher's step, a lead with slides takes the least-turned
    step of the same length the arm takes (here 60 degrees off: x may not grow, and the step
    is 45 degrees off x), which still gains on the teacher's direction; without slides, or
    once they are used up, the lead ends there."""
    robot = make_env(ExperimentConfig(env="armar3"))
    robot.feasible = lambda states, origins=None: np.asarray(states)[:, 0] <= 5000.0
    state = np.full(4, 5000.0)
    step = np.array([400.0, 400.0, 0.0, 0.0])
    assert coach_lead(_Teacher(True, step), np.zeros(3), robot, 20.0)(state) is None
    lead = coach_lead(_Teacher(True, step), np.zeros(3), robot, 20.0, slides=1)
    turned = lead(state)
    assert turned is not None and turned[0] <= 0.0
    assert np.linalg.norm(turned) == pytest.approx(np.linalg.norm(step))
    cosine = turned @ step / np.linalg.norm(step) ** 2
    assert cosine == pytest.approx(np.cos(np.radians(60.0)))
    assert lead(state) is None  # its one slide is used
    free = np.array([4000.0, 5000.0, 5000.0, 5000.0])
    assert np.allclose(coach_lead(_Teacher(True, step), np.zeros(3), robot, 20.0,
                                  slides=1)(free), step)  # nothing refused: no slide
    walled = np.array([400.0, 0.0, 0.0, 0.0])  # every turn below 90 degrees still grows x
    assert slide_step(walled, state, robot.feasible, robot.low, robot.high) is None


def test_a_led_trial_goes_on_leading_after_as_many_refusals_as_allowed() -> None:
    """A coach that leads into the border is refused there; with refusals=2 it leads on
    after its first two refused steps, so at least two led steps more."""
    def outward(_state: np.ndarray) -> np.ndarray:
        return np.array([-400.0, 0.0, 0.0, 0.0])

    agent, env = _paper_agent()
    once = led_trial(agent, env, outward, CoachRule())
    agent, env = _paper_agent()
    thrice = led_trial(agent, env, outward, CoachRule(), refusals=2)
    assert once.handed_over and thrice.handed_over
    assert thrice.coached_steps >= once.coached_steps + 2


def _row(familiarity: float, field: bool, coached: bool) -> dict:
    def trial(reached: bool) -> dict:
        return {"first_reached": reached, "first_over_optimal": 2.0, "first_steps": 10,
                "reached": [reached], "steps": [10]}

    return {"familiarity": familiarity, "field": trial(field), "field_coached": trial(coached)}


def test_coached_where_unknown_uses_the_coach_only_below_the_threshold() -> None:
    rows = [_row(0.1, False, True), _row(0.5, True, False), _row(0.95, True, False)]
    picked = [where_unknown(row, 0.5) for row in rows]
    assert [p["coached"] for p in picked] == [True, False, False]
    assert [p["first_reached"] for p in picked] == [True, True, True]
    assert not any(where_unknown(row, 0.0)["coached"] for row in rows)
    assert all(where_unknown(row, 1.01)["coached"] for row in rows)
    table = by_familiarity([{"test": rows}])
    assert [b["targets"] for b in table["bins"]] == [0, 1, 0, 0, 0, 1, 0, 0, 0, 1]
    assert table["bins"][1]["field"]["first_trial_success"] == 0.0
    assert table["bins"][1]["field_coached"]["first_trial_success"] == 1.0
    best = {t["threshold"]: t for t in table["thresholds"]}
    assert best[0.5]["first_trial_success"] == 1.0 and best[0.5]["coached_share"] == 1 / 3
    assert best[0.0]["first_trial_success"] == 2 / 3 and best[1.01]["coached_share"] == 1.0


def test_the_robot_arm_runs_the_coached_conditions() -> None:
    """On ARMAR-III every held-out target also gets the coach-led first trials (from zero and
    from the field), and field_coached_where_unknown is the one its familiarity picks."""
    robot = ExperimentConfig(env="armar3").with_overrides({"path_limit.initial": 60})
    gen = dataclasses.replace(SMALL, train_targets=1, trials_per_target=1, test_targets=1,
                              test_trials=2, coach_below_familiarity=0.5)
    box = TargetBox(np.array([-0.2, -0.9, 0.6]), np.array([0.9, 0.3, 1.6]))
    [row] = run_seed(robot, gen, 0, box)["test"]
    for learner in ("coached_from_zero", "field_coached"):
        assert len(row[learner]["steps"]) == 2
        assert 1 <= row[learner]["first_coached_steps"] <= row[learner]["first_steps"]
    coached = row["familiarity"] < 0.5
    picked = row["field_coached" if coached else "field"]
    assert row["field_coached_where_unknown"] == {**picked, "coached": coached}
    led = row["field_remembered"]
    assert row["remembered_else_coached"] == {
        **(led if led["remembered"] else row["field_coached_where_unknown"]),
        "remembered": led["remembered"]}
    # the coach's part of the path is the same whatever the learner knows (the same stream)
    assert (row["coached_from_zero"]["first_coached_steps"]
            == row["field_coached"]["first_coached_steps"])
    assert set(learners(robot, gen)) == {key for key, value in row.items()
                                         if isinstance(value, dict) and "first_reached" in value}


def test_the_neighbour_candidate_starts_from_the_nearest_training_targets_weights(
        monkeypatch) -> None:
    """generalize.nearest_trained: each held-out target is met by the paper's learner from
    the weights learned on the nearest training target (one layout for all of them)."""
    import reach_rl_ros.experiments.generalize as generalize

    gen = dataclasses.replace(SMALL, nearest_trained=True, trials_per_target=8)
    starts = []

    def spy(agent, env, trials, *args, **kwargs):
        starts.append(agent.q.learner_weights(0).copy())
        return run_trials(agent, env, trials, *args, **kwargs)

    monkeypatch.setattr(generalize, "run_trials", spy)
    _, weights = generalize.trained_neighbours(
        CONFIG, gen, make_env(CONFIG), 3, np.array([[0.3, 1.2, 0.9], [-0.5, 1.0, 0.2]]))
    assert weights.shape[0] == 2 and weights.any() and not np.array_equal(*weights)
    starts.clear()
    run = run_seed(CONFIG, gen, 3)
    train = np.array(run["train_targets"])
    for row in run["test"]:
        nearest = int(np.argmin(np.linalg.norm(train - np.array(row["target"]), axis=1)))
        assert row["nearest_trained"]["nearest"] == nearest
        assert len(row["nearest_trained"]["steps"]) == gen.test_trials
    # the training (2 targets), then per held-out target: field, per target, neighbour and
    # the memory-led field's trials after its led first one
    neighbour_starts = [starts[2 + 2 + 4 * j + 2] for j in range(len(run["test"]))]
    assert all(w.any() for w in neighbour_starts)  # learned weights, not zero
    assert "nearest_trained" not in run_seed(CONFIG, SMALL, 3)["test"][0]
