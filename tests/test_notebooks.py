"""Execute every notebook in notebooks/ (at reduced size) so that none can rot (04–07, the
slowest, only with `pytest -m slow`).

Notebooks read ``GAIACBP_QUICK=1`` from the environment and shrink their sample sizes. Each must
run top to bottom without error; their own cells assert what they show. The notebooks are stored
executed at full size by ``notebooks/execute.py`` (executed here in memory, never written back);
its cleaning of volatile output and the size limit of stored notebooks are checked too.
"""

import importlib.util
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))


# the notebooks of the forecast and the inference take ~45 s each at reduced size, those of the
# calibration, the epoch-level layer and the periods 1.5–4.5 min (fits and XLA compilation):
# opt-in (`pytest -m slow`), which keeps the default suite near 10 min on 2 cores; the
# precision notebook stays in it
SLOW_NOTEBOOKS = ("02-", "03-", "04-", "05-", "06-", "07-", "08-")
RUNS = [pytest.param(p, marks=pytest.mark.slow) if p.stem.startswith(SLOW_NOTEBOOKS) else p
        for p in NOTEBOOKS]


@pytest.mark.parametrize("path", RUNS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("GAIACBP_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell


def _execute_script():
    spec = importlib.util.spec_from_file_location("nb_execute", NOTEBOOK_DIR / "execute.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_stored_notebook_is_small(path):
    # figures are embedded: a stored notebook over the limit needs figures at a lower dpi
    assert path.stat().st_size <= _execute_script().MAX_MB * 1e6, path.stat().st_size


def test_execute_script_strips_volatile_output():
    ex = _execute_script()
    nb = nbformat.v4.new_notebook()
    nb.metadata["language_info"] = {"name": "python", "version": "3.11.7", "mimetype": "x"}
    cell = nbformat.v4.new_code_cell("run()")
    cell.metadata["execution"] = {"iopub.execute_input": "2025-01-01T00:00:00Z"}
    cell.metadata["tags"] = ["keep"]
    cell.outputs = [
        nbformat.v4.new_output("stream", name="stderr", text="warmup  10%\rwarmup  50%"),
        nbformat.v4.new_output("stream", name="stderr", text="\rsample 100%\r\nDone\n"),
        nbformat.v4.new_output("stream", name="stdout", text="result 1\n"),
    ]
    nb.cells = [nbformat.v4.new_markdown_cell("text"), cell]
    ex.clean(nb)
    assert nb.metadata["language_info"] == {"name": "python"}
    assert dict(cell.metadata) == {"tags": ["keep"]}
    # consecutive stderr chunks merged; each line keeps what follows its last carriage return
    assert [(o.name, o.text) for o in cell.outputs] == [("stderr", "sample 100%\nDone\n"),
                                                         ("stdout", "result 1\n")]
    nbformat.validate(nb)


def test_execute_script_arguments():
    ex = _execute_script()
    assert ex.find_notebooks([]) == NOTEBOOKS
    assert ex.find_notebooks(["01"]) == [p for p in NOTEBOOKS if p.stem.startswith("01-")]
    with pytest.raises(SystemExit, match="names 0 notebooks"):
        ex.find_notebooks(["99"])
    with pytest.raises(SystemExit) as exc:  # reduced-size outputs are never stored in place
        ex.main(["--quick"])
    assert exc.value.code == 2
