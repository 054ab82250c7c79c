"""``idiotypic``: the paper's idiotypic immune-network arbiter (paper §2).

Antigens (the 9 situations of :mod:`immunav.framework.nav.antigens`) stimulate antibodies (the 12 behaviours) through
the paratope mapping; antibodies stimulate and suppress each other through the idiotope mapping; concentrations
follow Farmer's equation (paper eq. 2) and the antibody of highest concentration acts. See ``docs/idiotypic.md``.

- :mod:`.network`: the dynamics; :mod:`.mappings`: the two mappings and their JSON file format;
  :mod:`.reinforcement`: the paper's reward/penalty learning; :mod:`.arbiter`: the plugin.
"""

from __future__ import annotations

from .arbiter import IdiotypicArbiter, IdiotypicArbiterV0, IdiotypicConfig, IdiotypicV0Config
from .mappings import ANTIBODY_NAMES, ANTIGEN_NAMES, Mapping, MappingError, default_mapping, naive_mapping
from .network import Dynamics, Network
from .reinforcement import ReinforcementParams, Reinforcer, situation_measure

__all__ = [
    "ANTIBODY_NAMES",
    "ANTIGEN_NAMES",
    "Dynamics",
    "IdiotypicArbiter",
    "IdiotypicArbiterV0",
    "IdiotypicV0Config",
    "IdiotypicConfig",
    "Mapping",
    "MappingError",
    "Network",
    "ReinforcementParams",
    "Reinforcer",
    "default_mapping",
    "naive_mapping",
    "situation_measure",
]
