"""Scripted baselines for cable_comanip_env (the env never imports this package)."""

from baselines.admittance import AdmittancePolicy

__all__ = ["AdmittancePolicy"]
