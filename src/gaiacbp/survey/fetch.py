"""The search's input from the Gaia archive: each host's ``EPOCH_ASTROMETRY`` DataLink product.

:func:`fetch_epochs` asks the archive, through astroquery's DataLink client
(:meth:`astroquery.gaia.GaiaClass.load_data`, ``retrieval_type="EPOCH_ASTROMETRY"``, one ECSV
file per source as the archive serves it), for the hosts not yet in the local cache, in chunks
of :data:`CHUNK` ids, and unpacks each bundle into ``CACHE/epochs/``; ``CACHE/fetched.json``
lists the ids asked for, so a rerun asks only for the rest (a host the archive has no epochs
for is asked once and then reported by the search as a host without epochs). The files are
read by the same reader as any other input (:func:`gaiacbp.astrometry.epochs.iter_sources`).
"""

import contextlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

from gaiacbp.io import InputError, dumps_json

CHUNK: int = 500  # ids per DataLink request
RELEASE = "Gaia DR4"
ESA_ARCHIVE = "https://gea.esac.esa.int/"


def _archive(url: str | None):
    from astroquery.gaia import GaiaClass

    url = url or ESA_ARCHIVE
    return GaiaClass(gaia_tap_server=url, gaia_data_server=url, show_server_messages=False)


def fetch_epochs(source_ids, cache: str | Path, *, url: str | None = None,
                 release: str = RELEASE, progress: bool = True) -> Path:
    """Fetch the epoch astrometry of ``source_ids`` into ``cache`` (module docstring) and
    return the folder of epoch files, ``cache``/epochs. ``url``: the archive (default ESA's)."""
    cache = Path(cache)
    folder = cache / "epochs"
    folder.mkdir(parents=True, exist_ok=True)
    done_path = cache / "fetched.json"
    done = set(json.loads(done_path.read_text())["source_ids"]) if done_path.exists() else set()
    todo = [int(s) for s in source_ids if int(s) not in done]
    if not todo:
        return folder
    from tqdm import tqdm

    gaia = _archive(url)
    bar = tqdm(total=len(todo), desc="fetching epochs", unit="source", disable=not progress)
    for i in range(0, len(todo), CHUNK):
        chunk = todo[i:i + CHUNK]
        with tempfile.TemporaryDirectory(dir=cache) as tmp, contextlib.chdir(tmp):
            try:
                _, bundle = gaia.load_data(chunk, data_release=release,
                                           retrieval_type="EPOCH_ASTROMETRY", format="ecsv",
                                           dump_to_file=True)
            except Exception as exc:  # noqa: BLE001 - HTTP, connection and server errors alike
                raise InputError(f"{url or ESA_ARCHIVE}: the DataLink request for "
                                 f"{len(chunk)} sources failed: "
                                 f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                                 ) from None
            with zipfile.ZipFile(bundle) as z:
                for name in z.namelist():
                    if not name.endswith("/"):
                        target = folder / Path(name).name
                        target.write_bytes(z.read(name))
        done.update(chunk)
        tmp_path = done_path.with_suffix(".tmp")
        tmp_path.write_text(dumps_json({"release": release, "source_ids": sorted(done)}) + "\n")
        os.replace(tmp_path, done_path)
        bar.update(len(chunk))
    bar.close()
    return folder


__all__ = ["CHUNK", "ESA_ARCHIVE", "fetch_epochs"]
