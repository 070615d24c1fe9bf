r"""The truth of a mock catalogue, ``truth.json``: strict JSON out, read back, and compared with
the model of a fit.

JSON has no infinity or NaN (Python's ``Infinity`` is rejected by strict readers: JavaScript,
``jq``, serde), so a non-finite number is written as ``null`` (:func:`gaiacbp.io.jsonable`). In
``truth.json`` a ``null`` where a number belongs is an infinite setting: ``"mass_edge_slope":
null`` is a slope of +∞ above M_max, the hard upper mass edge of the paper's model
(``models/sahlmann2015.toml``). Optional settings left unset (``gaia.duration_yr``,
``gaia.n_meas``: from the mission) are ``null`` as well;
:func:`gaiacbp.inference.catalogue.read_truth` tells the two apart by the settings schema and
restores the infinities.

:func:`model_mismatches` lists where the model that drew the mock and the model of a fit differ
in what the fit holds fixed — the population settings that are not sampled (``planets.*``), the
selection (``gaia.snr_threshold``, the mission length), the value of a hyperparameter with a
``fixed`` prior — and true values outside a sampled hyperparameter's prior. Such a fit answers
another question than the mock asks: e.g. a mock drawn from the paper's forward model (hard cut
at 30 M_J) and fitted with the soft edge of ``models/inference/default.toml`` (dN/dlnM ∝ M^-30
above M_max) recovers M_max a few per cent low, with a 90% interval that can exclude the truth.
"""

import math

from gaiacbp.config import HYPERPARAMETERS, ConfigError, ModelConfig, PlanetConfig, build
from gaiacbp.io import dumps_json

from .numpyro_model import resolve_priors

# the setting of the forward model that holds each hyperparameter's value (where it is not
# planets.<name>)
HYPERPARAMETER_SETTINGS: dict[str, str] = {
    "eta": "planets.occurrence", "mass_slope": "planets.mass_slope",
    "mass_max_mj": "planets.mass_max_mj", "sigma_phi_deg": "planets.sigma_phi_deg",
}


def truth_json(truth: dict) -> str:
    """``truth.json`` text: strictly valid JSON, infinities as ``null``."""
    return dumps_json(truth, indent=1)


def _same(a, b) -> bool:
    if isinstance(a, float | int) and isinstance(b, float | int) and not isinstance(a, bool):
        return a == b or math.isclose(a, b, rel_tol=1e-12)
    return a == b


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float | int) and not isinstance(v, bool) else repr(v)


def _fixed_of(model: ModelConfig) -> dict:
    """What a fit holds fixed, by setting name (the mission length resolved)."""
    # a hyperparameter's own setting is its value (compared through the priors below)
    sampled = {*HYPERPARAMETER_SETTINGS.values(), *(f"planets.{h}" for h in HYPERPARAMETERS)}
    out = {f"planets.{k}": getattr(model.planets, k)
           for k in PlanetConfig.__dataclass_fields__ if f"planets.{k}" not in sampled}
    out["gaia.snr_threshold"] = model.gaia.snr_threshold
    out["gaia mission length [d]"] = model.gaia.duration_day
    return out


def model_mismatches(truth: dict, model: ModelConfig) -> list[str]:
    """Where the mock of ``truth`` (from :func:`gaiacbp.inference.catalogue.read_truth`) and a fit
    under ``model`` differ in what the fit holds fixed; one short phrase each (see the module
    docstring)."""
    msgs = []
    if truth.get("settings"):
        try:
            drawn = _fixed_of(build(truth["settings"], str(truth.get("model", "truth.json"))))
        except ConfigError as exc:
            return [f"its settings cannot be read ({exc})"]
    else:  # an older truth.json: the fixed population settings only
        drawn = {f"planets.{k}": v for k, v in (truth.get("fixed") or {}).items()}
    used = _fixed_of(model)
    for key, v in drawn.items():
        if key in used and not _same(v, used[key]):
            msgs.append(f"{key} = {_fmt(v)} in the mock, {_fmt(used[key])} in the fit")
    hyper = truth["hyperparameters"]
    for name, spec in resolve_priors(model).items():
        if name not in hyper:
            continue
        x = hyper[name]
        if spec[0] == "fixed" and not _same(x, spec[1]):
            msgs.append(f"{name} = {_fmt(x)} in the mock, fixed at {_fmt(spec[1])} in the fit")
        elif spec[0] in ("uniform", "loguniform", "truncnormal") and not spec[-2] <= x <= spec[-1]:
            msgs.append(f"{name} = {_fmt(x)} in the mock, outside the fit's {spec[0]} prior "
                        f"[{_fmt(spec[-2])}, {_fmt(spec[-1])}]")
    return msgs


def mismatch_warning(truth: dict, model: ModelConfig, where: str = "truth.json") -> str | None:
    """The one-line warning of :func:`model_mismatches`, or None where the models agree."""
    msgs = model_mismatches(truth, model)
    if not msgs:
        return None
    return (f"the mock ({where}) was drawn under another model than the fit's ({model.source}): "
            + "; ".join(msgs) + ". The posterior answers the fit's model and can miss the truth")


__all__ = ["HYPERPARAMETER_SETTINGS", "mismatch_warning", "model_mismatches", "truth_json"]
