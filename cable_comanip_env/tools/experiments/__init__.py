"""The paper's eight experiments (Tognon et al., RA-L 2018 and its technical report), one module per family.

* :mod:`~cable_comanip_env.tools.experiments.base`: the result type, the episode runner, the
  steady-state read-outs and the set-ups shared by several experiments;
* :mod:`~cable_comanip_env.tools.experiments.regulation`: ``regulation`` (Figs 5-6);
* :mod:`~cable_comanip_env.tools.experiments.transport`: ``transport``, ``noise`` and
  ``uncertainty`` (tech report Figs 4-5, VI-A, VI-B);
* :mod:`~cable_comanip_env.tools.experiments.sensitivity`: ``mass_sensitivity``,
  ``anchor_sensitivity`` and ``convergence_time`` (VI-C, VI-D, VII-A; Figs 8-10);
* :mod:`~cable_comanip_env.tools.experiments.thrust`: ``thrust_cost`` (VII-B, Fig 11).

:mod:`cable_comanip_env.tools.reproduce` holds the registry and the public API.
"""
