"""Policies and training for the ramp-merge AVs, on top of the :mod:`ttc_sumo` environment.

* :mod:`agents.reference` -- the :class:`~agents.reference.Policy` protocol, the reference
  policies (idle, random, sumo), trace playback, :func:`~agents.reference.make_policy`;
* :mod:`agents.evaluate` -- the episode runner and :func:`~agents.evaluate.evaluate`;
* :mod:`agents.replay` -- one episode watched, recorded or checked against a trace;
* :mod:`agents.ppo`, :mod:`agents.rollout`, :mod:`agents.train`, :mod:`agents.workers` --
  shared-policy PPO (stable-baselines3) on the AVs' real transitions, SUMO worker processes;
* :mod:`agents.experiment` -- the paper's experiments on a pluggable executor.
"""
