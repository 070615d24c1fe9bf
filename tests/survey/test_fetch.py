"""``gaiacbp search --from-archive``: the Gaia archive's DataLink products through astroquery,
tested against a stand-in archive on 127.0.0.1 that serves ESA's own DR4 test file (this
machine reaches no archive)."""

import io
import threading
import urllib.parse
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from gaiacbp.astrometry.epochs import read_epochs
from gaiacbp.io import InputError
from gaiacbp.survey.fetch import fetch_epochs

INT2 = Path(__file__).resolve().parents[1] / "data" / "gaia_dr4_int2" / \
    "EPOCH_ASTROMETRY-Gaia DR4_INT2 1.ecsv"


@pytest.fixture
def archive():
    """A stand-in for the archive's DataLink endpoint: a zip of one ECSV per known id."""
    files = {str(sid): INT2.read_bytes() for sid in read_epochs(INT2).epochs}
    requests = []

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def do_POST(self):
            body = self.rfile.read(int(self.headers.get("Content-Length", 0))).decode()
            q = urllib.parse.parse_qs(body)
            requests.append((self.path, q))
            buf = io.BytesIO()
            with zipfile.ZipFile(buf, "w") as z:
                for i in q["ID"][0].split(","):
                    if i in files:
                        z.writestr(f"EPOCH_ASTROMETRY-Gaia DR4 {i}.ecsv", files[i])
            data = buf.getvalue()
            self.send_response(200)
            self.send_header("Content-Type", "application/zip")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_port}/", requests, [int(s) for s in files]
    srv.shutdown()


@pytest.mark.filterwarnings("ignore:.*no CCD observation used by AGIS")
def test_fetched_epochs_are_the_archive_file(archive, tmp_path):
    url, requests, known = archive
    folder = fetch_epochs([*known, 4242], tmp_path / "cache", url=url, progress=False)
    path, q = requests[0]
    assert path.endswith("/data")
    assert q["RETRIEVAL_TYPE"] == ["EPOCH_ASTROMETRY"] and q["RELEASE"] == ["Gaia DR4"]
    assert q["ID"] == [",".join(str(i) for i in [*known, 4242])]
    got, want = read_epochs(folder), read_epochs(INT2)
    assert set(got.epochs) == set(want.epochs)
    for sid, e in want.epochs.items():
        for a, b in zip(got.epochs[sid], e, strict=True):
            np.testing.assert_array_equal(a, b)
    # a rerun asks the archive for nothing it was asked before (the unknown id included)
    fetch_epochs([*known, 4242], tmp_path / "cache", url=url, progress=False)
    assert len(requests) == 1
    fetch_epochs([*known, 4242, 7], tmp_path / "cache", url=url, progress=False)
    assert requests[-1][1]["ID"] == ["7"]


def test_an_archive_that_cannot_be_reached_is_one_line(tmp_path):
    with pytest.raises(InputError, match="DataLink request for 1 sources failed"):
        fetch_epochs([1], tmp_path / "cache", url="http://127.0.0.1:9/", progress=False)
