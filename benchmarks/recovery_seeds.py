"""Recovery over several seeds: mocks at the fiducial point of an inference model, each fitted.

For every seed: ``draw_mock(model, key(seed))`` (the model file's own survey, 200 pc for
``periods.toml``), written and fitted by ``fit_catalogue`` (4 chains × 1000/1000, fixed here so
that runs stay comparable whatever the model file's ``[sampler]`` says; 20 posterior-predictive
draws). Per hyperparameter it reports the fit's summary (``gaiacbp.inference.fit.summarize``:
posterior mean, sd, the 5–95 % interval, R-hat, bulk ESS) and z = (mean − truth)/sd; over the
seeds, the fraction of 90 % intervals that hold the truth and Σ z² (≈ χ² with one degree of
freedom per seed when the posterior is calibrated and near-Gaussian: too large a sum means
posteriors too narrow or biased). One fit of a 200-pc periods mock takes ~2 min on this machine
when it is idle.

    .venv/bin/python benchmarks/recovery_seeds.py --model periods.toml --seeds 4 5 6 7
"""

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _harness import machine_info, write_json  # noqa: E402
from scipy import stats  # noqa: E402

from gaiacbp.config import load_model, models_dir  # noqa: E402
from gaiacbp.inference.catalogue import write_mock  # noqa: E402
from gaiacbp.inference.fit import fit_catalogue, summarize  # noqa: E402
from gaiacbp.inference.mock import draw_mock  # noqa: E402


def one_seed(model, seed: int, folder: Path) -> dict:
    t0 = time.perf_counter()
    mock = draw_mock(model, jax.random.key(seed))
    survey_path, det_path = write_mock(mock, folder / f"seed{seed}")[:2]
    truth = mock["truth"]["hyperparameters"]
    res = fit_catalogue(det_path, survey_path, model, chains=4, warmup=1000, samples=1000,
                        seed=0, progress_bar=False, predictive_draws=20)
    row = {"seed": seed, "n_det": mock["truth"]["n_detected"],
           "divergences": int(res.divergences), "wall_s": time.perf_counter() - t0}
    for k, s in summarize(res.idata, res.names).items():
        row[k] = {"truth": truth[k], **s, "z": (s["mean"] - truth[k]) / s["sd"]}
    return row


def summary(rows: list[dict]) -> dict:
    names = [k for k, v in rows[0].items() if isinstance(v, dict)]
    out = {}
    for k in names:
        z = np.array([r[k]["z"] for r in rows])
        inside = np.mean([r[k]["q05"] <= r[k]["truth"] <= r[k]["q95"] for r in rows])
        chi2 = float(np.sum(z * z))
        out[k] = {"inside_90": float(inside), "mean_z": float(z.mean()), "sum_z2": chi2,
                  "p_sum_z2": float(stats.chi2.sf(chi2, z.size))}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="periods.toml", help="file under models/inference/")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--json", metavar="PATH", help="also write the rows and the summary")
    args = ap.parse_args(argv)
    model = load_model(models_dir() / "inference" / args.model)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            rows.append(one_seed(model, seed, Path(tmp)))
            print(json.dumps(rows[-1]), flush=True)
    summ = summary(rows)
    for k, v in summ.items():
        print(f"{k:>20}: 90% intervals holding the truth {v['inside_90']:.2f}, mean z "
              f"{v['mean_z']:+.2f}, sum z^2 {v['sum_z2']:.1f} over {len(rows)} seeds "
              f"(p = {v['p_sum_z2']:.3f})")
    if args.json:
        write_json(args.json, {"machine": machine_info(), "model": args.model, "rows": rows,
                               "summary": summ})


if __name__ == "__main__":
    main()
