"""The test systems a scenario can name, by name.

Adding a network = one module under rlspaace/network/ that defines its data and a
`DEFINITION = NetworkDefinition(...)` (rlspaace.network.definition), plus one entry in
`_MODULES` below. The scenario schema validates bus, switch and inverter-site names
against the chosen definition and the builder calls `definition.build(...)`.
"""

from __future__ import annotations

import difflib

from rlspaace.errors import NetworkError
from rlspaace.network import cigre_mv_eu, cigre_mv_na
from rlspaace.network.definition import GridDefaults, NetworkDefinition, SiteDefault

_MODULES = (cigre_mv_na, cigre_mv_eu)

#: name -> definition of every registered network
NETWORKS: dict[str, NetworkDefinition] = {m.DEFINITION.name: m.DEFINITION for m in _MODULES}


class UnknownNetworkError(NetworkError):
    """A network name that is not in the registry."""


def get_network(name: str) -> NetworkDefinition:
    """The registered network `name`; UnknownNetworkError lists the valid names."""
    try:
        return NETWORKS[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), list(NETWORKS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UnknownNetworkError(
            f"unknown network {name!r}: expected one of {', '.join(sorted(NETWORKS))}{hint}"
        ) from None


__all__ = ["NETWORKS", "get_network", "NetworkDefinition", "GridDefaults", "SiteDefault", "UnknownNetworkError"]
