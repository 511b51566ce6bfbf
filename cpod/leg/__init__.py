"""The C-leg as an exact elastic rod (a Kirchhoff elastica): its quasi-static
equilibrium against the ground, by shooting (cpod.leg.elastica).  The reference the
paper's reduced leg is checked against (issue 21)."""

from cpod.leg.elastica import ElasticaState, toe_stance_equilibrium

__all__ = ["ElasticaState", "toe_stance_equilibrium"]
