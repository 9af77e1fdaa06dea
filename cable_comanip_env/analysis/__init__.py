"""Rollouts and metrics: the one implementation behind evaluation, comparison and training's periodic evaluation.

* :mod:`.rollout`: :func:`~.rollout.rollout` (one episode of a policy on the parallel env),
  :func:`~.rollout.rollouts`, the admittance baseline as a policy factory;
* :mod:`.episode`: :class:`~.episode.EpisodeTrace` and :class:`~.episode.EpisodeResult` (data);
* :mod:`.metrics`: convergence time, NaN-safe reductions, :func:`~.metrics.summarize` into one
  :class:`~.metrics.Summary`;
* :mod:`.jsonable`: the package's one JSON sanitizer;
* :mod:`.seeds`: the held-out seed contract.

Layer: above ``envs``, below ``learning`` and ``tools`` (see ``tests/test_layers.py``).
"""
