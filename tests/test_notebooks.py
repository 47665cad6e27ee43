"""The notebooks in notebooks/: each runs top to bottom (nbclient, fresh kernel) in its quick
mode (JAXCLUNK_QUICK=1: small grids, short horizon) and shows at least one figure, and every
number its text quotes is one it computes.

Each notebook keeps the numbers its prose quotes (inputs and results, in the units quoted) in a
dict `RECORD` that its last cell prints as `RECORD = {json}`. The prose check reads every number
in the notebook's Markdown — the static cells and the Markdown the cells generate — and requires
each to equal some recorded value to the precision it is written with (0.45 matches 0.4489; 1.6
does not match 1.44). It runs on the quick execution (the generated prose against the quick
numbers) and, without executing anything, on the committed notebooks (the stored prose against
the stored full-crest numbers), so a number typed into the text that the cells do not compute
fails either way. Not numbers: section references (§6), digits inside words (Tsit5), inline code,
link targets, heading and list numbering.
"""

import json
import os
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


#: Notebooks whose quick run is long enough (minutes: several compiled gradient programs)
#: to leave them to `-m slow` and keep the default run within the CI budget.
SLOW = {"sensitivity.ipynb": "≈ 3 min (182 s measured on 2 shared cores): six compiled gradient, sweep and exact programs"}

RECORD_PREFIX = "RECORD = "

_NUMBER = re.compile(r"(?<![\w.§^/])[-−]?[0-9]+(?:\.[0-9]+)?(?:e[-+]?[0-9]+)?(?![\w])")


def _prose(text: str) -> str:
    """Markdown without what is not prose: HTML comments, code, link targets, heading and list numbers."""
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"```.*?```", " ", text, flags=re.S)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\]\([^)]*\)", "] ", text)
    text = re.sub(r"(?m)^\s*#+\s*[0-9]+\.", " ", text)
    text = re.sub(r"(?m)^\s*[0-9]+\.\s", " ", text)
    return text


def prose_numbers(text: str) -> list[tuple[str, str]]:
    """(number as written, its context) for every number in the prose of Markdown `text`."""
    text = _prose(text)
    out = []
    for m in _NUMBER.finditer(text):
        token = m.group(0).rstrip(".")
        out.append((token, text[max(0, m.start() - 40):m.end() + 20].replace("\n", " ")))
    return out


def _tolerance(token: str) -> float:
    """Half a unit in the last place written."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals) * (1 + 1e-9)


def recorded_values(record) -> list[float]:
    """Every number in a record (nested dicts and lists; flags are not numbers)."""
    if isinstance(record, dict):
        return [v for x in record.values() for v in recorded_values(x)]
    if isinstance(record, list):
        return [v for x in record for v in recorded_values(x)]
    if isinstance(record, (int, float)) and not isinstance(record, bool):
        return [abs(float(record))]
    return []


def unmatched_numbers(texts, record) -> list[tuple[str, str]]:
    """The numbers in `texts` that equal no value of `record` to their written precision."""
    values = recorded_values(record)
    bad = []
    for text in texts:
        for token, context in prose_numbers(text):
            x, tol = abs(float(token.replace("−", "-"))), _tolerance(token)
            if not any(abs(v - x) <= tol for v in values):
                bad.append((token, context))
    return bad


def markdown_texts(nb) -> list[str]:
    """The static Markdown cells and the Markdown the code cells display."""
    texts = [c.source for c in nb.cells if c.cell_type == "markdown"]
    for c in nb.cells:
        for o in c.get("outputs", []) if c.cell_type == "code" else []:
            md = o.get("data", {}).get("text/markdown") if o.output_type in ("display_data", "execute_result") else None
            if md:
                texts.append(md if isinstance(md, str) else "".join(md))
    return texts


def notebook_record(nb) -> dict:
    """The `RECORD = {json}` line the last code cell prints."""
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    for o in last.get("outputs", []):
        if o.output_type == "stream":
            for line in o.text.splitlines():
                if line.startswith(RECORD_PREFIX):
                    return json.loads(line[len(RECORD_PREFIX):])
    raise AssertionError("the last code cell prints no 'RECORD = {...}' line")


def check_prose(nb, name: str):
    record = notebook_record(nb)
    bad = unmatched_numbers(markdown_texts(nb), record)
    assert not bad, f"{name}: numbers in the text that no cell computes (RECORD): " + "; ".join(
        f"{t!r} in '…{c}…'" for t, c in bad)
    return record


@pytest.mark.timeout(900)
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW else p
                                  for p in NOTEBOOKS], ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_quick(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("JAXCLUNK_QUICK", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend shows figures
    nb = nbformat.read(path, as_version=4)
    # run in a scratch directory: figures the notebook writes (out/...) land there
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors, errors
    images = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
        if o.output_type in ("display_data", "execute_result") and "image/png" in o.get("data", {})
    ]
    assert images, f"{path.name} produced no image output"
    check_prose(nb, f"{path.name} (quick run)")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_stored_prose_quotes_stored_numbers(path):
    """The committed notebook (outputs of the full crest) quotes only numbers its stored cells computed."""
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(path, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    printed = "".join(o.get("text", "") for o in first.get("outputs", []) if o.output_type == "stream")
    assert printed.startswith("full run"), f"{path.name}: the stored outputs are not from the full run: {printed[:80]!r}"
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    check_prose(nb, f"{path.name} (stored outputs)")


def test_prose_check_fails_on_a_number_no_cell_computes():
    nbformat = pytest.importorskip("nbformat")
    from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

    def notebook(prose, record):
        out = new_output("stream", name="stdout", text=RECORD_PREFIX + json.dumps(record) + "\n")
        shown = new_output("display_data", data={"text/markdown": prose})
        return new_notebook(cells=[new_markdown_cell("## 1. Heading, §6, `JAXCLUNK_QUICK=1`, Tsit5"),
                                   new_code_cell("say(...)", outputs=[shown]), new_code_cell("print(RECORD)", outputs=[out])])

    assert not unmatched_numbers(markdown_texts(notebook("energy up to 1.44 J, −0.45 J, 2.1e-05 m", {"e": 1.4449, "f": [-0.4489, 2.14e-5]})),
                                 {"e": 1.4449, "f": [-0.4489, 2.14e-5]})
    record = {"e": 1.44, "flag": True}
    nb = notebook("transmission impact energy up to 1.6 J", record)
    assert [t for t, _ in unmatched_numbers(markdown_texts(nb), record)] == ["1.6"]
    with pytest.raises(AssertionError, match="1.6"):
        check_prose(nb, "synthetic")
    assert [t for t, _ in prose_numbers("1 J at 7 Hz, 0.5–0.6 J")] == ["1", "7", "0.5", "0.6"]


def test_notebooks_found():
    assert NOTEBOOKS, "no notebooks in notebooks/"
