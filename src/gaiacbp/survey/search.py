"""``gaiacbp search``: DR4 epoch files and a hosts table → the survey, its detections, a report.

:func:`run_search` runs, in the output folder ``out``:

1. ``shards/`` — the input streamed once into shards of 256 matched sources
   (:mod:`.shards`); sources in the epochs but not in the hosts table, hosts without epochs and
   sources with too few transits are counted and listed, never dropped silently;
2. ``nulls/`` — the pooled null fits of the threshold (:mod:`.threshold`; skipped with a fixed
   ``threshold``);
3. ``campaign/`` and ``parts/`` — the search, one shard per batch (:mod:`.batch`);
4. the outputs (:mod:`.outputs`): ``survey.ecsv``, ``detections.ecsv``, ``candidates.ecsv``,
   ``report.json``.

Every stage is a resumable campaign (:mod:`gaiacbp.campaign`): after a kill, the same command
continues where it stopped and gives bit-identical results. ``search.json``, written first,
holds the settings and the input files; a rerun in the same folder with other settings or
other inputs is refused, naming what differs, and a folder holding anything else is refused.
"""

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from gaiacbp.astrometry.detection import SURVEY_FAP, snapped_span
from gaiacbp.campaign import run_campaign
from gaiacbp.io import InputError, dumps_json

from .batch import null_batch, search_batch
from .hosts import read_hosts
from .outputs import write_outputs
from .shards import SHARD_SIZE, input_fingerprint, write_shards
from .threshold import DEFAULT_NULLS, null_plan, pooled_threshold

MANIFEST = "search.json"


@dataclass(frozen=True)
class SearchSettings:
    """What a search is run with: ``fap`` (false-alarm probability per source of the pooled
    threshold), ``threshold`` (a fixed Δχ² instead: no null fits), ``n_nulls`` (pooled null
    fits), ``n_samples`` (posterior samples per detection), ``seed``, ``skip_bad`` (a bad
    source of a bulk file is reported and skipped instead of refusing the file), and of the
    population model the detections are for (:meth:`SearchSettings.for_model`):
    ``period_ratio`` (a fixed k: the detections' posteriors conditional on P_p = k P_bin;
    None: marginal over the period) and ``model`` (its file: a detection its likelihood
    cannot take is listed, not written, :func:`.outputs.within_support`)."""

    fap: float = SURVEY_FAP
    threshold: float | None = None
    n_nulls: int = DEFAULT_NULLS
    n_samples: int = 1000
    seed: int = 0
    skip_bad: bool = False
    period_ratio: float | None = None
    model: str = ""

    def for_model(self, model) -> "SearchSettings":
        """These settings for the population ``model``: its k (None with a period-ratio law)
        and its file."""
        p = model.planets
        return replace(self, period_ratio=None if p.has_period_law else float(p.period_ratio),
                       model=str(model.source))

    def check(self) -> None:
        """Refuse settings that cannot be right, in one line."""
        if not 0.0 < self.fap < 1.0:
            raise InputError(f"--fap {self.fap:g}: expected a probability in (0, 1)")
        if self.threshold is not None and not self.threshold > 0:
            raise InputError(f"--threshold {self.threshold:g}: expected a Δχ² > 0")
        if self.threshold is None and self.n_nulls < 100:
            raise InputError(f"--nulls {self.n_nulls}: at least 100 pooled null fits are "
                             f"needed for a threshold (default {DEFAULT_NULLS})")
        if self.n_samples < 10:
            raise InputError(f"--samples {self.n_samples}: expected at least 10")


def _claim(out: Path, manifest: dict) -> None:
    """Write ``search.json`` into a new or empty ``out``, or check that the one there is this
    search's (module docstring)."""
    path = out / MANIFEST
    if path.exists():
        have = json.loads(path.read_text())
        diff = [k for k in manifest if have.get(k) != manifest[k]]
        if "settings" in diff:
            diff = [f"settings.{k}" for k in manifest["settings"]
                    if have.get("settings", {}).get(k) != manifest["settings"][k]]
        if diff:
            raise InputError(f"{out}: holds a search with other {', '.join(diff)}; use another "
                             f"--out, or delete it to start afresh")
        return
    if out.exists() and any(out.iterdir()):
        raise InputError(f"{out}: is not empty and holds no search ({MANIFEST}); use a new "
                         f"or empty --out")
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps_json(manifest, indent=1) + "\n")


def run_search(inputs, hosts_path, out, model, settings: SearchSettings = SearchSettings(), *,
               scheduler: str | None = None, n_workers: int | None = None, worker_setup=None,
               progress: bool = True) -> dict:
    """Search the epoch files ``inputs`` for the hosts of ``hosts_path`` in ``out`` for the
    population ``model`` (a :class:`~gaiacbp.config.ModelConfig`; module docstring); returns
    the report (also ``out``/report.json)."""
    settings = settings.for_model(model)
    settings.check()
    out = Path(out)
    hosts = read_hosts(hosts_path)
    manifest = {"settings": asdict(settings), "inputs": input_fingerprint(inputs),
                "hosts": str(Path(hosts_path).resolve())}
    _claim(out, manifest)
    index = write_shards(inputs, hosts, out / "shards", skip_bad=settings.skip_bad,
                         progress=progress)
    if index["n_shards"] == 0:
        raise InputError(f"no source of the epochs can be searched: {len(index['not_in_hosts'])}"
                         f" not in {hosts_path}, {len(index['too_few_transits'])} with fewer "
                         f"than {index['min_transits']} transits")
    span = snapped_span(index["span_day"])
    common = {"scheduler": scheduler, "n_workers": n_workers, "worker_setup": worker_setup,
              "progress": progress}
    if settings.threshold is None:
        shards, per_source = null_plan(index["n_shards"], index["n_searched"], settings.n_nulls,
                                       SHARD_SIZE)
        nulls = run_campaign(null_batch, len(shards), out / "nulls", seed=settings.seed,
                             params={"shards": str(out / "shards"), "shard_of_batch": shards,
                                     "n_per_source": per_source, "span": span},
                             name="null fits", **common)
        n_tr = [n for r in nulls.results for n in r["n_transits"]]
        d = [x for r in nulls.results for x in r["null_delta_chi2"]]
        threshold = pooled_threshold(n_tr, d, settings.fap)
    else:
        threshold = {"value": float(settings.threshold), "error": 0.0, "fap": None,
                     "n_null": 0, "classes": []}
    res = run_campaign(search_batch, index["n_shards"], out / "campaign",
                       seed=settings.seed + 1,
                       params={"shards": str(out / "shards"), "parts": str(out / "parts"),
                               "threshold": threshold["value"], "span": span,
                               "n_samples": settings.n_samples,
                               "period_ratio": settings.period_ratio},
                       name="search", **common)
    return write_outputs(out, res.results, index, hosts, threshold, span, settings, model,
                         wall_s={"search": res.wall_s})


__all__ = ["MANIFEST", "SearchSettings", "run_search"]
