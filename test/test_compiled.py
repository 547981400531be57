"""The compiled engine (reach_rl_ros.learners.compiled) computes exactly what the numpy loop does.

Records, weights, the undo journal and the random streams must agree bit for bit after a run,
on every option the engine supports; where it does not apply, "auto" takes numpy and
"compiled" says why.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import numpy as np
import pytest

import reach_rl_ros.learners
from reach_rl_ros.config import ConfigError, ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env, run_condition
from reach_rl_ros.learners.batch import LearnerBatch, select_engine
from reach_rl_ros.learners.engine import EngineBatch
from reach_rl_ros.learners.records import TrialRecords

pytest.importorskip("numba")

SMALL = {"kernels.count": 2000, "path_limit.initial": 100, "protocol.train_trials": 10,
         "protocol.test_trials": 6}

CONFIGS = {
    "default D+35": {},
    "A touch only, gamma 0.3": {"reward.structure": "A", "learning.discount": 0.3},
    "B": {"reward.structure": "B", "reward.punishment_max": 0.0},
    "C": {"reward.structure": "C"},
    "C1": {"reward.structure": "C1"},
    "C2": {"reward.structure": "C2", "reward.slope": 0.2},
    "D_const": {"reward.structure": "D_const"},
    "D_away threshold": {"reward.structure": "D_away", "reward.away_threshold": 0.05},
    "D_away": {"reward.structure": "D_away"},
    "E": {"reward.structure": "E"},
    "no touch bonus": {"reward.touch_bonus": False},
    "shared punishment": {"reward.punishment_mode": "shared", "reward.punishment_max": 100.0},
    "mean rule": {"learning.update_rule": "mean"},
    "gamma 0.5, bootstrap at touch": {"learning.discount": 0.5,
                                      "learning.bootstrap_at_touch": True},
    "swept touch": {"paper_arm.touch_detection": "swept"},
    "fixed limit": {"path_limit.fixed": True, "path_limit.initial": 60},
    "no undo": {"path_limit.undo_failed": False},
    "undo keeps decreases": {"path_limit.undo_keeps_decreases": True},
    "frozen test phase": {"protocol.learn_during_test": False},
    "per-component noise": {"action.noise_model": "per_component"},
    "no noise, smooth intended": {"action.noise_fraction": 0.0,
                                  "action.smooth_with": "intended"},
    "few retries, start at a border": {"action.max_retries": 1,
                                       "paper_arm.start_deg": [1.0, 359.0, 200.0, 2.0]},
    "brute-force index, big kernels": {"kernels.index": "brute_force",
                                       "kernels.diameter_min": 3000.0,
                                       "kernels.diameter_max": 5000.0},
}


def _batch(config: ExperimentConfig, learners: int = 3) -> LearnerBatch:
    return LearnerBatch(make_env(config), [(4, i) for i in range(learners)], config.kernels,
                        config.action, config.learning, config.reward, config.path_limit)


def _learn(config: ExperimentConfig) -> np.ndarray:
    p = config.protocol
    return np.concatenate([np.ones(p.train_trials, dtype=bool),
                           np.full(p.test_trials, p.learn_during_test)])


def _assert_same(a: LearnerBatch, rec_a: TrialRecords, b: LearnerBatch,
                 rec_b: TrialRecords) -> None:
    for name in ("steps", "reached", "path_limit", "returns", "retries", "learned"):
        np.testing.assert_array_equal(getattr(rec_a, name), getattr(rec_b, name), err_msg=name)
    assert np.array_equal(a.q.weights, b.q.weights)
    assert a.n == b.n
    for learner in range(a.n):
        ja, jb = a.q.learner_journal(learner), b.q.learner_journal(learner)
        assert np.array_equal(ja.weights, jb.weights)
        assert np.array_equal(ja.dirty, jb.dirty)
        assert np.array_equal(ja.backup[ja.dirty], jb.backup[jb.dirty])
        sa, sb = a.streams.learner_stream(learner), b.streams.learner_stream(learner)
        assert np.array_equal(sa.buffer, sb.buffer)
        assert sa.position == sb.position
        assert sa.generator.bit_generator.state == sb.generator.bit_generator.state


def _both(overrides: dict) -> tuple[LearnerBatch, TrialRecords, LearnerBatch, TrialRecords]:
    config = ExperimentConfig().with_overrides({**SMALL, **overrides})
    learn = _learn(config)
    reference, fast = _batch(config), _batch(config)
    rec_ref = reference.run(learn.size, learn=learn, engine="numpy")
    rec_fast = fast.run(learn.size, learn=learn, engine="compiled")
    assert (reference.last_engine, fast.last_engine) == ("numpy", "compiled")
    return reference, rec_ref, fast, rec_fast


@pytest.mark.parametrize("overrides", CONFIGS.values(), ids=CONFIGS.keys())
def test_compiled_equals_numpy_bit_for_bit(overrides: dict) -> None:
    _assert_same(*_both(overrides))


def test_the_configurations_exercise_every_branch_of_a_trial() -> None:
    """The comparisons above mean something only if the runs succeed, fail (and are undone),
    retry at borders and refill the normal buffers; this fails if the small setting stops
    covering that."""
    seen = {"reached": 0, "failed": 0, "retries": 0, "refilled": 0}
    for overrides in (CONFIGS["default D+35"], CONFIGS["few retries, start at a border"],
                      CONFIGS["A touch only, gamma 0.3"]):
        _, _, fast, rec = _both(overrides)
        seen["reached"] += int(rec.reached.sum())
        seen["failed"] += int((~rec.reached).sum())
        seen["retries"] += int(rec.retries.sum())
        seen["refilled"] += int(rec.steps.sum(axis=1).max() > fast.streams.block)
    assert all(seen.values()), seen


def test_a_second_run_continues_where_the_first_left_off() -> None:
    config = ExperimentConfig().with_overrides(SMALL)
    reference, fast = _batch(config), _batch(config)
    for _ in range(2):
        rec_ref = reference.run(6, engine="numpy")
        rec_fast = fast.run(6, engine="compiled")
        _assert_same(reference, rec_ref, fast, rec_fast)


def test_a_whole_condition_is_identical_and_reproducible() -> None:
    config = ExperimentConfig().with_overrides({**SMALL, "protocol.repeats": 4})
    fast = run_condition(config.with_overrides({"protocol.engine": "compiled"}))
    again = run_condition(config.with_overrides({"protocol.engine": "auto"}), chunk_size=1)
    slow = run_condition(config.with_overrides({"protocol.engine": "numpy"}))
    assert fast["timing"]["engines"] == ["compiled"] == again["timing"]["engines"]
    assert slow["timing"]["engines"] == ["numpy"]
    assert fast["runs"] == again["runs"] == slow["runs"]
    assert fast["summary"] == slow["summary"]


def test_auto_takes_numpy_where_the_compiled_engine_does_not_apply() -> None:
    arena = ExperimentConfig(env="arena2d").with_overrides({"kernels.count": 100})
    batch = _batch(arena, learners=1)
    assert select_engine("auto", batch, None) == "numpy"
    with pytest.raises(ValueError, match="paper arm only, not Arena2D"):
        select_engine("compiled", batch, None)
    gaussian = _batch(ExperimentConfig().with_overrides(
        {**SMALL, "kernels.activation": "gaussian"}), learners=1)
    with pytest.raises(ValueError, match="binary kernels only"):
        select_engine("compiled", gaussian, None)
    paper = _batch(ExperimentConfig().with_overrides(SMALL), learners=1)
    assert select_engine("auto", paper, None) == "compiled"
    assert select_engine("auto", paper, 0) == "numpy"  # traced paths: numpy records them
    with pytest.raises(ValueError, match="does not trace"):
        paper.run(2, trace_learner=0, engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        select_engine("fast", paper, None)


def test_engine_setting_is_checked_by_name() -> None:
    with pytest.raises(ConfigError, match=r"protocol\.engine"):
        ExperimentConfig().with_overrides({"protocol.engine": "gpu"})


# -- the port is declared: it names what it ports and reaches only public state --------------

COMPILED = Path(reach_rl_ros.learners.__file__).with_name("compiled.py")


def _private_accesses(source: str) -> list[str]:
    """Accesses to an underscore attribute (not a dunder) of anything but a name the module
    itself defines at its top level (its own helpers, such as ``_Arm``)."""
    tree = ast.parse(source)
    own: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            own.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            own.update(t.id for t in targets if isinstance(t, ast.Name))
    return [f"line {node.lineno}: {ast.unparse(node)}" for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and node.attr.startswith("_")
            and not (node.attr.startswith("__") and node.attr.endswith("__"))
            and not (isinstance(node.value, ast.Name) and node.value.id in own)]


def test_the_private_state_check_finds_what_it_should() -> None:
    assert _private_accesses("q._backup[0] = 1.0") == ["line 1: q._backup"]
    assert _private_accesses("x = streams.learner_stream(0)._next") != []
    assert _private_accesses("import numba\nv = numba.__version__") == []
    assert _private_accesses("_Own = 1\nv = _Own._fields") == []


def test_the_compiled_engine_touches_no_private_state_of_other_objects() -> None:
    assert _private_accesses(COMPILED.read_text()) == []


def test_the_compiled_engine_does_not_import_the_batch_it_serves() -> None:
    """batch.py imports the port lazily; the port sees a batch only as an EngineBatch."""
    imported = set()
    for node in ast.walk(ast.parse(COMPILED.read_text())):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module)
            imported.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
    assert "reach_rl_ros.learners.batch" not in imported
    assert "reach_rl_ros.learners.engine.EngineBatch" in imported


def test_a_learner_batch_is_what_the_port_reads() -> None:
    batch = _batch(ExperimentConfig().with_overrides(SMALL), learners=1)
    assert isinstance(batch, EngineBatch)
    members = {name for name, value in vars(EngineBatch).items() if isinstance(value, property)}
    assert members == {"env", "n", "dims", "layouts", "q", "streams", "action", "learning",
                       "reward", "limit_config", "kernels_config"}


def _resolve(dotted: str) -> object:
    """The object a dotted name under reach_rl_ros names (module, then attributes)."""
    parts = f"reach_rl_ros.{dotted}".split(".")
    for cut in range(len(parts), 0, -1):
        try:
            target: object = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            target = getattr(target, attr)
        return target
    raise ImportError(dotted)


def test_the_port_table_names_functions_that_exist() -> None:
    from reach_rl_ros.learners import compiled

    doc = compiled.__doc__ or ""
    table = doc[doc.index("compiled function"):doc.index("The port touches")]
    ported = re.findall(r"``((?:core|envs|learners)\.[\w.]+)``", table)
    own = re.findall(r"``(_\w+)``", table)
    assert len(ported) >= 12 and len(own) >= 7
    for name in ported:
        assert callable(_resolve(name)), name
    for name in own:
        assert hasattr(compiled, name), name
    for name in ("QField.q_values_flat", "QField.update", "QField.commit", "QField.rollback",
                 "normalised_steps", "smooth", "motor_noise", "retry_inside", "step_reward",
                 "constraint_punishment", "unit_rewards", "next_path_limit"):
        assert name in table, name
