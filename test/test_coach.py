"""node_logic.coach: the teachers (natural posture, learned policy) and the coach's loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.config import Armar3Config, ConfigError, ExperimentConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
from reach_rl_ros.core.actions import action_deltas
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import LEARNER, ReachingAgent, run_trials
from reach_rl_ros.learners.weights import target_key
from reach_rl_ros.node_logic.coach import CoachLoop, PolicyTeacher
from reach_rl_ros.robot.natural_teacher import NaturalPostureTeacher
from reach_rl_ros.robot.sf_params import natural_posture

TARGET = np.array(Armar3Config().target)
DEFAULT = CoachNodeConfig()


class Sent:
    def __init__(self) -> None:
        self.steps: list[np.ndarray] = []
        self.logs: list[tuple[str, str]] = []

    def loop(self, config: CoachNodeConfig = DEFAULT) -> CoachLoop:
        return CoachLoop(config, lambda step, stamp: self.steps.append(step),
                         lambda lvl, text: self.logs.append((lvl, text)))


def test_natural_posture_steps_are_a_step_long_and_end_at_the_posture() -> None:
    teacher = NaturalPostureTeacher(DEFAULT)
    bounds = DEFAULT.bounds()
    goal = bounds.to_units(teacher.posture_deg(TARGET))
    state = bounds.to_units(np.array([15.0, 75.0, 90.0, 0.0]))  # the learner's start
    steps = 0
    while not np.allclose(state, goal, atol=1e-9):
        step = teacher.step_units(state, TARGET)
        left = goal - state
        assert np.linalg.norm(step) == pytest.approx(min(DEFAULT.step_length,
                                                         np.linalg.norm(left)))
        np.testing.assert_allclose(step / np.linalg.norm(step), left / np.linalg.norm(left))
        state = state + step
        steps += 1
        assert steps < 100
    assert np.linalg.norm(teacher.step_units(goal, TARGET)) == 0.0
    assert 10 <= steps <= 25  # straight in kernel units: 4440 units / 250


def test_the_fitted_scale_brings_the_modelled_hand_nearest_the_target() -> None:
    teacher = NaturalPostureTeacher(DEFAULT)
    t = teacher.to_shoulder_frame(TARGET)
    best = teacher.scale_for(t)

    def miss(scale: float) -> float:
        return float(np.linalg.norm(teacher.model_hand(natural_posture(t, scale)) - t))

    assert all(miss(best) <= miss(s) + 1e-9 for s in np.linspace(0.3, 3.0, 271))
    assert miss(best) < miss(1.0)
    fixed = NaturalPostureTeacher(CoachNodeConfig(posture_scale=1.0))
    np.testing.assert_allclose(np.radians(fixed.posture_deg(TARGET)),
                               np.clip(natural_posture(t, 1.0), *np.radians(
                                   [DEFAULT.low_deg, DEFAULT.high_deg])))


def test_the_coach_defaults_match_the_armar3_arm_and_its_posture_touches(tmp_path: Path) -> None:
    """The two-segment model (shoulder, lengths) is the packaged ARMAR-III right arm to 5 mm,
    and the natural posture for the default target puts the real TCP inside the target."""
    from reach_rl_ros.robot.armar3_urdf import build_urdf
    from reach_rl_ros.robot.kinematics import ArmKinematics

    urdf = tmp_path / "armar3.urdf"
    urdf.write_text(build_urdf())
    kin = ArmKinematics(urdf, Armar3Config().kinematics())
    np.testing.assert_allclose(DEFAULT.shoulder_position, kin.shoulder, rtol=0, atol=1e-12)
    np.testing.assert_allclose(LearnerNodeConfig().shoulder_position, kin.shoulder, rtol=0,
                               atol=1e-12)
    for axis in ("lateral_axis", "forward_axis", "up_axis"):
        assert getattr(DEFAULT, axis) == getattr(kin.config, axis), axis
    teacher = NaturalPostureTeacher(DEFAULT)
    rng = np.random.default_rng(0)
    for _ in range(50):
        joints = rng.uniform(kin.lower, kin.upper)
        joints[4:] = 0.0  # forearm roll and wrist held, as the learner holds them
        state = kin.forward(joints)
        modelled = teacher.model_hand(state.parameters)
        assert np.linalg.norm(modelled - teacher.to_shoulder_frame(state.tcp_position)) < 5e-3
    posture = np.radians(teacher.posture_deg(TARGET))
    hand = kin.forward(kin.joints_for(posture)).tcp_position
    assert np.linalg.norm(hand - TARGET) < Armar3Config().target_radius  # 62 mm of 80


def _trained_agent(tmp_path: Path) -> tuple[ReachingAgent, Path]:
    cfg = ExperimentConfig(env="armar3").with_overrides({"kernels.count": 2000,
                                                         "path_limit.initial": 300})
    agent = ReachingAgent(4, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                          cfg.path_limit)
    agent.target = target_key(TARGET, DEFAULT.target_resolution)
    run_trials(agent, make_env(cfg), 4)
    path = tmp_path / "teacher.npz"
    agent.save(path)
    return agent, path


def test_the_policy_teacher_steps_along_the_learned_delta(tmp_path: Path) -> None:
    agent, path = _trained_agent(tmp_path)
    teacher = PolicyTeacher(path, 250.0, seed=0)
    key = agent.target
    assert teacher.targets == [key]
    rng = np.random.default_rng(1)
    checked = 0
    start = Armar3Config().to_units(np.array(Armar3Config().start_deg))
    for state in np.clip(start + rng.normal(0.0, 1500.0, (200, 4)), 0.0, 10000.0):
        active = agent.index.active(LEARNER, state[None])
        delta = action_deltas(agent.q.q_values(active).reshape(1, 4, 2))[0]
        if active.counts[0] == 0 or not np.any(delta):
            continue
        step = teacher.step_units(state, key)
        np.testing.assert_allclose(step, 250.0 * delta / np.linalg.norm(delta))
        checked += 1
    assert checked > 20
    with pytest.raises(KeyError, match="no policy"):
        teacher.step_units(np.full(4, 5000.0), "target@0,0,0")


def test_the_coach_loop_answers_new_states_and_repeats_for_a_staying_one() -> None:
    sent = Sent()
    loop = sent.loop()
    state = np.radians([15.0, 75.0, 90.0, 0.0])
    assert loop.on_state(state, 0.0) is None  # no target yet
    loop.set_target(TARGET)
    step = loop.on_state(state, 0.0)
    assert step is not None and len(sent.steps) == 1
    assert loop.on_state(state, 0.1) is None  # the same state, soon: nothing
    assert loop.on_state(state, 0.25) is not None  # after republish_s: again
    moved = state + np.radians([0.5, 0, 0, 0])
    assert loop.on_state(moved, 0.26) is not None  # a new state: at once
    # the step is the teacher's, converted from kernel units to radians
    bounds = DEFAULT.bounds()
    units = NaturalPostureTeacher(DEFAULT).step_units(bounds.to_units(np.degrees(state)), TARGET)
    span = np.array(DEFAULT.high_deg) - np.array(DEFAULT.low_deg)
    np.testing.assert_allclose(step, np.radians(units * span / 10000.0))
    with pytest.raises(ValueError, match="4 finite"):
        loop.on_state(np.array([np.nan, 0, 0, 0]), 1.0)
    with pytest.raises(ValueError, match="finite"):
        loop.set_target(np.array([0.0, np.inf, 1.0]))


def test_a_policy_without_the_target_is_reported_and_sends_nothing(tmp_path: Path) -> None:
    _, path = _trained_agent(tmp_path)
    sent = Sent()
    loop = sent.loop(CoachNodeConfig(source="policy", weights_dir=str(path.parent),
                                     weights_file=path.name))
    loop.set_target(TARGET + 0.2)
    assert loop.on_state(np.radians([15.0, 75.0, 90.0, 0.0]), 0.0) is None
    assert any(level == "warn" and "no policy" in text for level, text in sent.logs)
    loop.set_target(TARGET)
    assert loop.on_state(np.radians([15.0, 75.0, 90.0, 0.0]), 0.0) is not None


def test_a_target_at_the_shoulder_is_reported_and_sends_nothing() -> None:
    """No natural posture points at the shoulder itself: the coach warns and stays quiet
    (it must not crash on such a target message), then coaches the next target as usual."""
    shoulder = np.array(DEFAULT.shoulder_position)
    teacher = NaturalPostureTeacher(DEFAULT)
    assert not teacher.knows(shoulder)
    with pytest.raises(ValueError, match="from the shoulder"):
        teacher.posture_deg(shoulder)
    sent = Sent()
    loop = sent.loop()
    state = np.radians([15.0, 75.0, 90.0, 0.0])
    loop.set_target(shoulder)
    assert loop.on_state(state, 0.0) is None
    assert loop.on_state(state + np.radians([1.0, 0, 0, 0]), 1.0) is None
    assert sent.steps == []
    assert [lvl for lvl, text in sent.logs if "at the shoulder" in text] == ["warn"]
    # 2e-9 m ahead is a target (above AT_SHOULDER_M), even for the fitted scales up to 4
    # that would bring target / scale within AT_SHOULDER_M
    near = shoulder + 2e-9 * np.array(DEFAULT.forward_axis)
    assert teacher.knows(near)
    assert np.all(np.isfinite(teacher.posture_deg(near)))
    loop.set_target(near)
    assert loop.on_state(state, 2.0) is not None
    loop.set_target(TARGET)
    assert loop.on_state(state, 3.0) is not None and len(sent.steps) == 2


def test_bad_coach_configs_and_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no weights file"):
        CoachLoop(CoachNodeConfig(source="policy", weights_dir=str(tmp_path),
                                  weights_file="no.npz"))
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a reach_rl_ros weights file"):
        CoachLoop(CoachNodeConfig(source="policy", weights_dir=str(tmp_path),
                                  weights_file=junk.name))
    with pytest.raises(ConfigError, match="source"):
        CoachNodeConfig(source="oracle")
    with pytest.raises(ConfigError, match="unit vector"):
        CoachNodeConfig(up_axis=(0.0, 0.0, 2.0))
    with pytest.raises(ConfigError, match="orthonormal"):
        CoachNodeConfig(forward_axis=(0.0, 1.0, 0.0))  # along lateral_axis (0, −1, 0)
    with pytest.raises(ConfigError, match="step_length"):
        CoachNodeConfig(step_length=0.0)
    loop = CoachLoop(DEFAULT)
    with pytest.raises(ValueError, match="no weights file"):
        loop.set_config(CoachNodeConfig(source="policy", weights_dir=str(tmp_path),
                                        weights_file="x"))
    assert loop.config == DEFAULT  # nothing changed


def test_the_stamp_label_names_the_state_answered() -> None:
    from types import SimpleNamespace

    from reach_rl_ros.node_logic.inputs import labelled_stamp, stamp_label

    def message(label: str | None) -> SimpleNamespace:
        dims = [] if label is None else [SimpleNamespace(label=label)]
        return SimpleNamespace(layout=SimpleNamespace(dim=dims))

    assert stamp_label((12, 5)) == "stamp 12.000000005"
    assert labelled_stamp(message(stamp_label((1797150752, 565867382)))) == (1797150752, 565867382)
    for label in (None, "", "step", "stamp 12", "stamp 12.5", "stamp x.000000005"):
        assert labelled_stamp(message(label)) is None, label  # matched by arrival time instead
    sent = Sent()
    loop = CoachLoop(DEFAULT, lambda step, stamp: sent.steps.append(stamp))
    loop.set_target(TARGET)
    loop.on_state(np.radians([15.0, 75.0, 90.0, 0.0]), 0.0, stamp=(3, 4))
    assert sent.steps == [(3, 4)]  # the stamp of the state answered goes with the step
