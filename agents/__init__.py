"""Policies and training for the ramp-merge AVs, on top of the :mod:`ttc_sumo` environment.

* :mod:`agents.reference` -- the :class:`~agents.reference.Policy` protocol, the reference
  policies (idle, random, sumo), trace playback, the :data:`~agents.reference.POLICIES`
  registry and :func:`~agents.reference.make_policy`;
* :mod:`agents.evaluate` -- the episode runner and :func:`~agents.evaluate.evaluate`;
* :mod:`agents.replay` -- one episode watched, recorded or checked against a trace;
* :mod:`agents.ppo`, :mod:`agents.rollout`, :mod:`agents.train`, :mod:`agents.workers` --
  shared-policy PPO (stable-baselines3) on the AVs' real transitions, SUMO worker processes;
  :mod:`agents.train_config` (:class:`~agents.train_config.TrainConfig`, without torch);
  :mod:`agents.model_files` (model zips and the config they carry), :mod:`agents.controller`
  (shipped controllers);
* :mod:`agents.experiment` -- the paper's experiments on a pluggable executor; the
  :data:`~agents.methods.METHODS` and :data:`~agents.executors.EXECUTORS` registries;
* :mod:`agents.ray_cluster`, :mod:`agents.ray_executor`, :mod:`agents.ray_workers` -- Ray
  (optional): experiments as tasks, a run's SUMO workers as actors.

Every extensible name (policies, methods, executors) is a :class:`ttc_sumo.registry.Registry`;
no module here imports, directly or through others, a module that imports it back.
"""
