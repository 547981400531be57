"""Gymnasium adapters: the project's tasks as Gymnasium envs (:mod:`.envs`, registered by
:mod:`.registration`) and the paper's learner as an agent for them (:mod:`.agent`).

Only this subpackage (and the package's ``__init__``, which registers the ids) imports
gymnasium; the learning core stays numpy-only. Nothing is imported here, so that registering
the ids on ``import reach_rl_ros`` costs gymnasium's import alone.
"""
