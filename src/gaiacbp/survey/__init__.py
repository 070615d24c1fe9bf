"""Survey: a real search, from Gaia DR4 epoch files and a hosts table to the survey and its
detections — the stage between the astrometry (the cascade, the posteriors) and yields (the
selection's levels) below and the inference above, which reads what it writes.

* :mod:`.hosts` — the hosts table and the stellar-mass check;
* :mod:`.fetch` — the epoch files from the Gaia archive (astroquery's DataLink), cached;
* :mod:`.shards` — the input streamed once into shards (bounded memory);
* :mod:`.threshold` — the pooled null distribution and the survey's threshold;
* :mod:`.selection` — each source's own P_det from its epochs;
* :mod:`.classify` — the detection rule and the classes;
* :mod:`.detections` — posterior samples in the catalogue's format;
* :mod:`.batch` — the campaigns' batch functions;
* :mod:`.outputs` — survey, detections, candidates, report;
* :mod:`.injection` — planets injected into the searched sources' own epochs, the check of
  the selection;
* :mod:`.search` — :func:`run_search`, the whole road.
"""

from .classify import CLASSES, binary_seen, classify, passes_rule
from .detections import detection_table
from .hosts import STELLAR_MASS_MSUN, Hosts, check_stellar_mass, read_hosts
from .search import SearchSettings, run_search
from .selection import alpha_limits, source_selection, unit_noncentralities

__all__ = [
    "CLASSES",
    "STELLAR_MASS_MSUN",
    "Hosts",
    "SearchSettings",
    "alpha_limits",
    "binary_seen",
    "check_stellar_mass",
    "classify",
    "detection_table",
    "passes_rule",
    "read_hosts",
    "run_search",
    "source_selection",
    "unit_noncentralities",
]
