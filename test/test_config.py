"""reach_rl_ros.config.components: validation by field name, dict round trips, --set parsing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from reach_rl_ros.config import (
    UNITS_PER_TURN,
    ActionConfig,
    ConfigError,
    ExperimentConfig,
    KernelConfig,
    LearningConfig,
    PaperArmConfig,
    PathLimitConfig,
    ProtocolConfig,
    RewardConfig,
    parse_value,
)

NAN = float("nan")


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: ActionConfig(step_length=0.0), "action.step_length"),
        (lambda: ActionConfig(step_length=-250.0), "action.step_length"),
        (lambda: ActionConfig(step_length=NAN), "action.step_length"),
        (lambda: ActionConfig(smoothing=0.0), "action.smoothing"),
        (lambda: ActionConfig(noise_model="gaussian"), "action.noise_model"),
        (lambda: RewardConfig(structure="F"), "reward.structure"),
        (lambda: RewardConfig(structure="d"), "reward.structure"),
        (lambda: RewardConfig(punishment_mode="global"), "reward.punishment_mode"),
        (lambda: KernelConfig(count=0), "kernels.count"),
        (lambda: KernelConfig(count=-5), "kernels.count"),
        (lambda: KernelConfig(count=2.0), "kernels.count"),
        (lambda: KernelConfig(diameter_min=2000.0, diameter_max=1000.0), "kernels.diameter_max"),
        (lambda: KernelConfig(index="kdtree"), "kernels.index"),
        (lambda: KernelConfig(cell_size=100.0), "kernels.cell_size"),
        (lambda: RewardConfig(touch_bonus="yes"), "reward.touch_bonus"),
        (lambda: PaperArmConfig(start_deg=(200.0, NAN, 200.0, 200.0)), "paper_arm.start_deg"),
        (lambda: PaperArmConfig(start_deg=(200.0, 200.0, 200.0)), "paper_arm.start_deg"),
        (lambda: PaperArmConfig(start_deg=(200.0, 200.0, 200.0, 361.0)), "paper_arm.start_deg"),
        (lambda: PaperArmConfig(target_radius=0.0), "paper_arm.target_radius"),
        (lambda: LearningConfig(learning_rate=NAN), "learning.learning_rate"),
        (lambda: LearningConfig(learning_rate=0.0), "learning.learning_rate"),
        (lambda: LearningConfig(learning_rate=True), "learning.learning_rate"),
        (lambda: LearningConfig(discount=1.0), "learning.discount"),
        (lambda: LearningConfig(update_rule="sarsa"), "learning.update_rule"),
        (lambda: PathLimitConfig(initial=0), "path_limit.initial"),
        (lambda: PathLimitConfig(success_factor=0.5), "path_limit.success_factor"),
        (lambda: ProtocolConfig(train_trials=0, test_trials=0), "protocol"),
        (lambda: ExperimentConfig(env="mujoco"), "env"),
    ],
)
def test_invalid_value_is_rejected_naming_the_field(build, field):
    with pytest.raises(ConfigError) as info:
        build()
    assert field in str(info.value)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_defaults_are_the_papers_numbers():
    cfg = ExperimentConfig()
    assert cfg.kernels.count == 10000
    assert (cfg.kernels.diameter_min, cfg.kernels.diameter_max) == (1382.0, 3358.0)
    assert cfg.kernels.space_size == UNITS_PER_TURN == 10000.0
    assert cfg.action.smoothing == 0.6
    assert cfg.action.noise_fraction == 0.07
    assert (cfg.path_limit.initial, cfg.path_limit.success_factor,
            cfg.path_limit.failure_increment) == (1000, 2.5, 20)
    assert cfg.paper_arm.target_radius * 2 == pytest.approx(0.84)
    assert cfg.paper_arm.segment_lengths == (1.0, 1.0)


def test_the_default_learner_keeps_eq5s_constraints_and_the_presets_name_the_others():
    from reach_rl_ros.config.presets import (
        BEYOND_PAPER_LEARNER,
        FAITHFUL_LEARNER,
        MEASURED_LEARNER,
    )

    cfg = ExperimentConfig()
    learning = (cfg.action.step_length, cfg.learning.learning_rate, cfg.learning.discount)
    assert learning == (400.0, 0.97, 0.4)  # measured: docs/RESULTS.md, the faithful learner
    assert cfg.learning.learning_rate < 1.0 and cfg.learning.discount < 1.0  # eq. 5
    assert ExperimentConfig().with_overrides(FAITHFUL_LEARNER.overrides) == cfg
    assert FAITHFUL_LEARNER.within_the_paper and MEASURED_LEARNER.within_the_paper
    assert not BEYOND_PAPER_LEARNER.within_the_paper  # μ = 1
    beyond = cfg.with_overrides(BEYOND_PAPER_LEARNER.overrides)
    assert (beyond.learning.learning_rate, beyond.learning.discount) == (1.0, 0.0)


def test_start_units_maps_degrees_onto_kernel_space():
    arm = PaperArmConfig(start_deg=(0.0, 90.0, 180.0, 360.0))
    assert arm.start_units == pytest.approx((0.0, 2500.0, 5000.0, 10000.0))


def test_vectors_are_normalised_to_float_tuples():
    arm = PaperArmConfig(start_deg=[10, 20, 30, 40], target=[0, 1, 2])
    assert arm.start_deg == (10.0, 20.0, 30.0, 40.0)
    assert isinstance(arm.target, tuple) and arm.target == (0.0, 1.0, 2.0)


def _non_default_config() -> ExperimentConfig:
    return ExperimentConfig(
        kernels=KernelConfig(count=1234, cell_size=1500.0),
        action=ActionConfig(step_length=123.0, noise_model="per_component",
                            smooth_with="intended"),
        learning=LearningConfig(learning_rate=0.3, discount=0.9, update_rule="mean",
                                bootstrap_at_touch=True),
        reward=RewardConfig(structure="E", slope=0.1, punishment_max=7.0,
                            punishment_mode="shared"),
        path_limit=PathLimitConfig(initial=500, failure_increment=0, undo_failed=False),
        paper_arm=PaperArmConfig(start_deg=(10.0, 20.0, 30.0, 40.0), target=(0.1, 0.2, 0.3),
                                 touch_detection="swept"),
        protocol=ProtocolConfig(train_trials=3, test_trials=4, repeats=2, seed=9,
                                learn_during_test=False),
    )


@pytest.mark.parametrize("cfg", [ExperimentConfig(), _non_default_config()])
def test_to_dict_from_dict_round_trip(cfg):
    data = cfg.to_dict()
    assert ExperimentConfig.from_dict(data) == cfg
    # Through JSON, tuples become lists; the result must still compare equal.
    assert ExperimentConfig.from_dict(json.loads(json.dumps(data))) == cfg


def test_from_dict_partial_sections_keep_other_defaults():
    cfg = ExperimentConfig.from_dict({"reward": {"structure": "B"}})
    assert cfg.reward.structure == "B"
    assert cfg.reward.slope == RewardConfig().slope
    assert cfg.kernels == KernelConfig()


def test_numpy_scalars_are_accepted():
    assert KernelConfig(count=np.int64(2000)).count == 2000
    assert LearningConfig(learning_rate=np.float32(0.5)).learning_rate == 0.5


def test_from_dict_unknown_section_is_named():
    with pytest.raises(ConfigError, match="rewards"):
        ExperimentConfig.from_dict({"rewards": {"structure": "B"}})


def test_from_dict_unknown_field_is_named():
    with pytest.raises(ConfigError, match=r"reward\.strcture"):
        ExperimentConfig.from_dict({"reward": {"strcture": "B"}})


def test_from_dict_section_must_be_a_mapping():
    with pytest.raises(ConfigError, match="kernels"):
        ExperimentConfig.from_dict({"kernels": 10000})


def test_from_dict_validates_values():
    with pytest.raises(ConfigError, match=r"action\.step_length"):
        ExperimentConfig.from_dict({"action": {"step_length": -1.0}})


def test_with_overrides_sets_one_field_and_copies():
    base = ExperimentConfig()
    cfg = base.with_overrides({"reward.structure": "C", "kernels.count": 500,
                               "paper_arm.start_deg": [1, 2, 3, 4]})
    assert cfg.reward.structure == "C"
    assert cfg.kernels.count == 500
    assert cfg.paper_arm.start_deg == (1.0, 2.0, 3.0, 4.0)
    assert cfg.reward.punishment_max == base.reward.punishment_max
    assert base.reward.structure == "D" and base.kernels.count == 10000


@pytest.mark.parametrize("key", ["reward.strcture", "rewards.structure", "structure",
                                 "reward.structure.x", "kernels"])
def test_with_overrides_unknown_key_is_named(key):
    with pytest.raises(ConfigError) as info:
        ExperimentConfig().with_overrides({key: "B"})
    assert repr(key) in str(info.value)


def test_with_overrides_invalid_value_is_rejected():
    with pytest.raises(ConfigError, match=r"action\.step_length"):
        ExperimentConfig().with_overrides({"action.step_length": 0})
    with pytest.raises(ConfigError, match=r"learning\.learning_rate"):
        ExperimentConfig().with_overrides({"learning.learning_rate": parse_value("nan")})


def test_with_overrides_top_level_env():
    assert ExperimentConfig().with_overrides({"env": "paper-arm"}).env == "paper-arm"
    with pytest.raises(ConfigError, match="env"):
        ExperimentConfig().with_overrides({"env": "gym"})


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("3", 3),
        ("-4", -4),
        ("0.5", 0.5),
        ("1e3", 1000.0),
        ("true", True),
        ("False", False),
        ("D_const", "D_const"),
        ("paper-arm", "paper-arm"),
        ("1,2.5,x", [1, 2.5, "x"]),
        ("true,false", [True, False]),
    ],
)
def test_parse_value(text, expected):
    value = parse_value(text)
    assert value == expected
    assert type(value) is type(expected)
    if isinstance(expected, list):
        assert [type(v) for v in value] == [type(v) for v in expected]


def test_parse_value_nan_is_a_float_that_config_rejects():
    value = parse_value("nan")
    assert isinstance(value, float) and math.isnan(value)


def test_from_dict_partial_reward_section_keeps_the_experiment_defaults():
    # A file giving only reward.structure must not switch the default punishment (35) off.
    default = ExperimentConfig()
    assert default.reward.punishment_max == 35.0
    cfg = ExperimentConfig.from_dict({"reward": {"structure": "B"}})
    assert cfg.reward.punishment_max == default.reward.punishment_max


def test_armar3_steps_convert_like_differences_of_postures() -> None:
    from reach_rl_ros.config import Armar3Config

    bounds = Armar3Config()
    a, b = np.array([10.0, 20.0, 30.0, 40.0]), np.array([12.0, 15.0, 31.0, 70.0])
    np.testing.assert_allclose(bounds.step_to_units(b - a),
                               bounds.to_units(b) - bounds.to_units(a))
    np.testing.assert_allclose(bounds.step_to_degrees(bounds.step_to_units(b - a)), b - a)
