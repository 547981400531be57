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


# -- a given layout: the agent's index and Q field, compiled -----------------------------------

AGENT_CONFIGS = {
    "default": {},
    "mean rule, gamma 0.5": {"learning.update_rule": "mean", "learning.discount": 0.5},
    "undo keeps decreases": {"path_limit.undo_keeps_decreases": True},
}


def _agent_run(config: ExperimentConfig, engine: str, trials: int = 8,
               layout: object = None) -> tuple[object, list]:
    from reach_rl_ros.learners.agent import ReachingAgent, run_trials

    env = make_env(config)
    agent = ReachingAgent((5, 2), env.dims, config.kernels, config.action, config.learning,
                          config.reward, config.path_limit, env.low, env.high,
                          touch_distance=getattr(env, "radius", None), layout=layout,
                          engine=engine)
    learn = np.ones(trials, dtype=bool)
    learn[-2] = False  # a frozen trial among them
    return agent, run_trials(agent, env, trials, learn=learn)


def _assert_agents_same(a: object, b: object) -> None:
    assert np.array_equal(a.weights(), b.weights())
    ja, jb = a.q.learner_journal(0), b.q.learner_journal(0)
    assert np.array_equal(ja.dirty, jb.dirty)
    sa, sb = a.streams.learner_stream(0), b.streams.learner_stream(0)
    assert sa.position == sb.position
    assert sa.generator.bit_generator.state == sb.generator.bit_generator.state


@pytest.mark.parametrize("env", ["paper-arm", "armar3"])
@pytest.mark.parametrize("overrides", AGENT_CONFIGS.values(), ids=AGENT_CONFIGS.keys())
def test_an_agent_on_the_compiled_index_and_q_is_bit_identical(env: str, overrides: dict
                                                               ) -> None:
    config = ExperimentConfig(env=env).with_overrides(
        {"kernels.count": 4000, "path_limit.initial": 150, **overrides})
    slow, slow_results = _agent_run(config, "numpy")
    fast, fast_results = _agent_run(config, "compiled")
    assert (slow.engine, fast.engine) == ("numpy", "compiled")
    assert type(fast.index).__name__ == "LayoutIndex"
    assert fast_results == slow_results
    assert not all(r.reached for r in slow_results)  # failed trials, undone
    assert any(r.reached for r in slow_results) or overrides  # and successes, by default
    _assert_agents_same(slow, fast)


def test_a_target_field_slice_learns_the_same_on_both_engines() -> None:
    """Slices activate dozens of kernels at a state (numpy's pairwise sums of Q in play)."""
    from reach_rl_ros.config import KernelConfig
    from reach_rl_ros.learners.agent import run_trials
    from reach_rl_ros.learners.target_field import TargetBox, TargetField

    config = ExperimentConfig(env="paper-arm").with_overrides({"path_limit.initial": 150})
    kernels = KernelConfig(count=20_000, diameter_min=5500.0, diameter_max=9500.0)
    box = TargetBox(np.full(3, -2.0), np.full(3, 2.0))
    fields, results = [], []
    for engine in ("numpy", "compiled"):
        env = make_env(config)
        field = TargetField(kernels, 4, box, np.random.default_rng(3))
        for i, target in enumerate((np.asarray(env.target), np.array([0.5, 1.0, 0.7]))):
            sliced = field.agent_for(target, (1, i), config.action, config.learning,
                                     config.reward, config.path_limit, env.low, env.high,
                                     env.radius, engine=engine)
            assert sliced.agent.engine == engine
            results.append(run_trials(sliced.agent, env, 5))
            active = sliced.agent.index.active(np.array([0]), np.full((1, 4), 5000.0))
            assert active.counts[0] > 16
            field.keep(sliced)
        fields.append(field.weights)
    assert results[:2] == results[2:]
    assert np.array_equal(fields[0], fields[1]) and fields[0].any()


def test_the_layout_index_finds_the_grid_index_sets() -> None:
    from reach_rl_ros.config import KernelConfig
    from reach_rl_ros.core.kernels import GridIndex, KernelLayout
    from reach_rl_ros.learners.compiled import LayoutIndex

    config = KernelConfig(count=3000)
    layout = KernelLayout.sample(config, 4, np.random.default_rng(0))
    grid, fast = GridIndex([layout], config), LayoutIndex([layout], config)
    rng = np.random.default_rng(1)
    states = np.vstack([rng.uniform(-500.0, 10_500.0, (300, 4)),  # outside the cube too
                        np.floor(rng.uniform(0, 10, (50, 4))) * 1000.0])  # on cell borders
    for s in states:
        ref = grid.active(np.array([0]), s[None])
        got = fast.active(np.array([0]), s[None])
        assert np.array_equal(ref.ids, got.ids) and np.array_equal(ref.counts, got.counts)
        assert np.array_equal(ref.rows, got.rows)


def test_the_layout_q_field_computes_what_the_q_field_computes() -> None:
    from reach_rl_ros.core.kernels import ActiveSet
    from reach_rl_ros.core.qfield import QField
    from reach_rl_ros.learners.compiled import LayoutQField

    rng = np.random.default_rng(2)
    slow, fast = QField(1, 500, 4), LayoutQField(1, 500, 4)
    start = rng.normal(size=slow.weights.shape) * 10.0 ** rng.uniform(-6, 6, (500, 8))
    slow.set_learner_weights(0, start.reshape(500, 4, 2))
    fast.set_learner_weights(0, start.reshape(500, 4, 2))
    for step in range(200):
        n = int(rng.integers(0, 300))
        ids = np.sort(rng.choice(500, n, replace=False))
        active = ActiveSet(rows=np.zeros(n, dtype=np.int64), ids=ids, counts=np.array([n]))
        q = slow.q_values_flat(active)
        assert np.array_equal(q, fast.q_values_flat(active))
        columns = 2 * np.arange(4)[None] + (rng.random((1, 4)) < 0.5)
        targets = rng.normal(size=(1, 4))
        reference = q[:, 0::2] if step % 3 == 0 else None
        learning = None if step % 5 else np.array([step % 2 == 0])
        for field in (slow, fast):
            field.update(active, columns, targets, 0.9, reference, learning)
        assert np.array_equal(slow.weights, fast.weights)
        if step % 7 == 6:
            assert slow.rollback(0, step % 2 == 0) == fast.rollback(0, step % 2 == 0)
    assert not np.array_equal(slow.weights, start)
    with pytest.raises(ValueError, match="expected shape"):
        fast.update(active, columns[:, :3], targets, 0.9)


def test_an_agent_takes_numpy_where_the_compiled_index_does_not_apply() -> None:
    from reach_rl_ros.core.kernels import KernelLayout
    from reach_rl_ros.learners.agent import agent_engine

    config = ExperimentConfig().with_overrides({"kernels.count": 100})
    arena = ExperimentConfig(env="arena2d").with_overrides({"kernels.count": 100})
    gaussian = config.with_overrides({"kernels.activation": "gaussian"})
    agent, _ = _agent_run(gaussian, "auto", trials=2)
    assert agent.engine == "numpy"
    with pytest.raises(ValueError, match="binary kernels only"):
        _agent_run(gaussian, "compiled", trials=2)

    flat = KernelLayout.sample(arena.kernels, 2, np.random.default_rng(0))
    assert agent_engine("auto", flat, arena.kernels) == "numpy"
    with pytest.raises(ValueError, match="4-D layouts, not 2-D"):
        agent_engine("compiled", flat, arena.kernels)
    layout = KernelLayout.sample(config.kernels, 4, np.random.default_rng(0))
    assert agent_engine("auto", layout, config.kernels) == "compiled"
    with pytest.raises(ValueError, match="binary kernels only"):
        agent_engine("compiled", layout, gaussian.kernels)
    outside = KernelLayout(layout.centers - 5000.0, layout.radii)
    assert agent_engine("auto", outside, config.kernels) == "numpy"
    with pytest.raises(ValueError, match="engine must be one of"):
        agent_engine("fast", layout, config.kernels)


def test_generalize_runs_the_same_on_both_engines_and_auto_is_compiled(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from reach_rl_ros.config import GeneralizeConfig, KernelConfig
    from reach_rl_ros.experiments.generalize import run_seed
    from reach_rl_ros.learners import agent as agent_module

    chosen: list[str] = []
    original = agent_module.agent_engine

    def recording(*args: object) -> str:
        chosen.append(original(*args))
        return chosen[-1]

    monkeypatch.setattr(agent_module, "agent_engine", recording)

    gen = GeneralizeConfig(train_targets=2, trials_per_target=3, test_targets=2, test_trials=2,
                           field=KernelConfig(count=20_000, diameter_min=4000.0,
                                              diameter_max=7000.0))
    config = ExperimentConfig(env="paper-arm").with_overrides({"path_limit.initial": 100})
    assert config.protocol.engine == "auto"  # the experiments' default
    runs = []
    for engine in ("numpy", "compiled", "auto"):
        chosen.clear()
        runs.append(run_seed(config.with_overrides({"protocol.engine": engine}), gen, 0))
        assert chosen and set(chosen) == {"numpy" if engine == "numpy" else "compiled"}
    assert runs[0] == runs[1] == runs[2]
    assert any(row["field"]["reached"][0] for row in runs[0]["test"]) or runs[0]["train_trials"]
