"""Builds the .ipynb notebooks from the percent-format scripts beside them (`# %%` cells,
`# %% [markdown]` for text) and executes them, so the shipped notebooks are known to run.

    python notebooks/make_notebooks.py            # all *.py notebooks here
"""
import pathlib
import sys

import nbformat
from nbclient import NotebookClient

HERE = pathlib.Path(__file__).parent


def to_notebook(source: str) -> nbformat.NotebookNode:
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


def main(paths):
    for path in paths or sorted(HERE.glob("[0-9]*.py")):
        path = pathlib.Path(path)
        nb = to_notebook(path.read_text())
        NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(HERE.parent)}}).execute()
        out = path.with_suffix(".ipynb")
        nbformat.write(nb, out)
        print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
