"""Analyses built on converged solutions and on the solver layer: sensitivities
(manipulator Jacobian, platform compliance and stiffness; exported here), stability and
buckling modes, load sweeps and critical loads, continuation, several equilibria, the
energy, workspace slices, design studies (each in its module; studies in the package
``study``)."""

from .sensitivity import Linearisation, body_jacobian, compliance, linearise, stiffness

__all__ = ["Linearisation", "linearise", "body_jacobian", "compliance", "stiffness"]
