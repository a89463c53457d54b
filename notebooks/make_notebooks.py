"""Builds the .ipynb notebooks from the percent-format scripts beside them (`# %%` cells,
`# %% [markdown]` for text) and executes them in the repository root, so the shipped
notebooks are known to run and their outputs are those of that run. The notebooks write
their figures to $HIKER_FIGURES (default docs/figures: the figures the README shows);
HIKER_NB_SMALL=1 runs them at the test suite's small sizes.

    python notebooks/make_notebooks.py                         # every notebook here
    python notebooks/make_notebooks.py notebooks/02_dykan.py   # one
"""
import pathlib
import sys
import time

import nbformat
from nbclient import NotebookClient

HERE = pathlib.Path(__file__).parent
ROOT = HERE.parent


def to_notebook(source: str) -> nbformat.NotebookNode:
    """The notebook of a percent-format script: a cell per `# %%` block; markdown blocks
    lose their leading "# "."""
    nb = nbformat.v4.new_notebook()
    cells, kind, lines = [], None, []

    def flush():
        text = "\n".join(lines).strip("\n")
        if kind == "markdown":
            text = "\n".join(l[2:] if l.startswith("# ") else l.lstrip("#") for l in text.splitlines())
            cells.append(nbformat.v4.new_markdown_cell(text))
        elif kind == "code" and text:
            cells.append(nbformat.v4.new_code_cell(text))

    for line in source.splitlines():
        if line.startswith("# %%"):
            flush()
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        elif kind is not None:
            lines.append(line)
    flush()
    nb.cells = cells
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def execute(nb: nbformat.NotebookNode, timeout: int = 1800, path: pathlib.Path = ROOT) -> nbformat.NotebookNode:
    """Run every cell top to bottom in a fresh python3 kernel started in `path` (the
    repository root; the tests start it in notebooks/, as Jupyter does), inheriting this
    process's environment; raises CellExecutionError on the first error."""
    NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(path)}}).execute()
    return without_timestamps(nb)


def without_timestamps(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """Drop the kernel's per-cell execution timestamps and number the cell ids: they change
    on every run (diffs of a rebuilt notebook show only its outputs) and the timestamps are
    ~10 % of a notebook's bytes."""
    for i, cell in enumerate(nb.cells):
        cell.metadata.pop("execution", None)
        cell.id = f"cell-{i}"
    return nb


def main(paths):
    for path in paths or sorted(HERE.glob("[0-9]*.py")):
        path = pathlib.Path(path)
        started = time.perf_counter()
        nb = execute(to_notebook(path.read_text()))
        out = path.with_suffix(".ipynb")
        nbformat.write(nb, out)
        print(f"wrote {out} ({time.perf_counter() - started:.0f} s)", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
