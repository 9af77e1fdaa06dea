"""The user-facing tools on top of :mod:`cable_comanip_env.analysis`: evaluation with the Theorem-3
check (:mod:`.evaluate`), the comparison harness (:mod:`.compare`), the throughput benchmark
(:mod:`.bench`), their shared presentation (:mod:`.formatting`, :mod:`.plots`, :mod:`.progress`,
:mod:`.outputs`) and the ``cable-comanip`` command line (:mod:`.cli`).
"""
