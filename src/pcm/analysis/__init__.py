"""Analyses built on converged solutions: sensitivities (manipulator Jacobian, platform
compliance and stiffness), and more to come (workspace, load sweeps, stability)."""

from .sensitivity import Linearisation, body_jacobian, compliance, linearise, stiffness

__all__ = ["Linearisation", "linearise", "body_jacobian", "compliance", "stiffness"]
