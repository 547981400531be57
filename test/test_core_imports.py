"""The learning core imports and runs with numpy alone (no ROS, Pinocchio, scipy, matplotlib,
numba: the compiled engine is optional; no gymnasium or ray: the package imports without
them and only then skips registering its Gymnasium ids)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):
    BLOCKED = ("rclpy", "pinocchio", "scipy", "matplotlib", "yaml", "tqdm", "numba",
               "gymnasium", "ray")
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.BLOCKED:
            raise ImportError(f"blocked in this test: {name}")
        return None

sys.meta_path.insert(0, Block())
import numpy as np
from reach_rl_ros import config, envs
from reach_rl_ros.core import actions, kernels, qfield, rewards
from reach_rl_ros.learners import agent, batch as session, engine
from reach_rl_ros.experiments import protocol as experiment
from reach_rl_ros.coaching import protocol as coaching
from reach_rl_ros.node_logic import coach, learner_loop
from reach_rl_ros.robot import armar3_urdf, joint_motion, sf_params
from reach_rl_ros.config import nodes as node_config
cfg = config.ExperimentConfig().with_overrides({"kernels.count": 500, "path_limit.initial": 30})
env = experiment.make_env(cfg)
batch = session.LearnerBatch(env, [(0, 0)], cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                             cfg.path_limit)
assert isinstance(batch, engine.EngineBatch)
rec = batch.run(2)
assert rec.steps.shape == (1, 2)
tiny = cfg.with_overrides({"protocol.repeats": 1, "protocol.train_trials": 1,
                           "protocol.test_trials": 1})
assert tiny.protocol.engine == "auto"
assert experiment.run_chunk(tiny, [0])["engine"] == "numpy"
try:
    experiment.run_chunk(tiny.with_overrides({"protocol.engine": "compiled"}), [0])
    raise AssertionError("engine 'compiled' ran without numba")
except RuntimeError as exc:
    assert "needs numba" in str(exc), exc
arena = coaching.arena_defaults().with_overrides({"kernels.count": 100})
small = coaching.CoachingConfig(teacher_trials=2, coached_trials=1, free_trials=2)
row = coaching.run_repeat(arena, small, 0, ("no_recurrence",))
assert len(row["variants"]["no_recurrence"]["free"]) == 2
loop = coach.CoachLoop(node_config.CoachNodeConfig())
loop.set_target(np.array([0.62, -0.3, 1.4]))
assert loop.on_state(np.radians([15.0, 75.0, 90.0, 0.0]), 0.0) is not None
print("core ok")
"""


def test_core_runs_without_optional_libraries() -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "core ok" in out.stdout


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """Every ``from reach_rl_ros... import`` in a module (top level and inside functions)."""
    import ast

    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("reach_rl_ros"):
            out.append((node.lineno, node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out.extend((node.lineno, a.name, []) for a in node.names
                       if a.name.startswith("reach_rl_ros"))
    return out


def test_config_is_a_leaf_layer() -> None:
    bad = [f"{path.name}:{line} {module}"
           for path in sorted((ROOT / "reach_rl_ros" / "config").glob("*.py"))
           for line, module, _ in _imports(path)
           if not (module + ".").startswith("reach_rl_ros.config.")]
    assert not bad, bad


def test_no_module_imports_another_ones_private_names() -> None:
    bad = [f"{path.relative_to(ROOT)}:{line} {module} {name}"
           for path in sorted((ROOT / "reach_rl_ros").rglob("*.py"))
           for line, module, names in _imports(path)
           for name in names if name.startswith("_")]
    assert not bad, bad
