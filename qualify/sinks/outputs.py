"""The campaign's files made from its results document, the seam a new sink plugs into.

At the end of a campaign ``qualify run`` calls :func:`write_outputs` with the campaign's
folder and its results document (the content of ``results.json``, docs/outputs.md), and
``qualify judge`` calls it again after re-judging, so every output agrees with the
verdicts. It writes each registered output, then ``results.json`` last. An output is a
file name in ``<out>/<campaign>/`` and a writer ``write(path, document)``; ``junit.xml``
is one. A new sink is one call (docs/extending.md, recipe 3)::

    register_output("criteria.csv", write_criteria_csv)

What a writer does: write ``path`` atomically (:func:`qualify.io.files.atomic_write`),
so that an interrupted campaign leaves the old file or the new one, and read nothing but
the document (each run's own files are in ``runs/<run-id>/``, listed in its record). A
write that fails raises ``OSError``, which ``qualify run`` reports with the file it could
not write, the finished runs kept. The run files (``signals.parquet``, the recordings,
the report pages) are written by the workers and the report, not here.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from qualify.sinks.junit import write_junit
from qualify.sinks.results import write_results

Writer = Callable[[Path, dict[str, Any]], None]

RESULTS_FILE = "results.json"
# what else a campaign's folder holds (the report's pages, the runs, the campaign marker)
RESERVED = frozenset({RESULTS_FILE, "index.html", "manifest.html", "runs"})

_OUTPUTS: dict[str, Writer] = {}


def register_output(file: str, write: Writer) -> None:
    """Have every campaign write ``<out>/<campaign>/<file>`` with ``write(path, document)``.

    Raises ``ValueError`` for a name that is not a plain file name, one the campaign's
    folder holds already, or one another writer writes."""
    if not file or Path(file).name != file or file.startswith(".") or file in RESERVED:
        raise ValueError(
            f"output {file!r}: expected a file name of its own in the campaign's folder "
            f"(not a path, a hidden file or one of {', '.join(sorted(RESERVED))})"
        )
    if file in _OUTPUTS:
        other = _OUTPUTS[file]
        raise ValueError(
            f"output {file!r} is already written by {other.__module__}.{other.__qualname__}"
        )
    _OUTPUTS[file] = write


def unregister_output(file: str) -> None:
    """Stop writing an output (a test's, or a plug-in's)."""
    del _OUTPUTS[file]


def output_files() -> list[str]:
    """The files :func:`write_outputs` writes, in order (``results.json`` last)."""
    return [*_OUTPUTS, RESULTS_FILE]


def write_outputs(folder: Path, document: dict[str, Any]) -> None:
    """Write every registered output of the campaign in ``folder``, then ``results.json``
    (last: a campaign folder with a current results.json has all its outputs)."""
    for file, write in _OUTPUTS.items():
        write(folder / file, document)
    write_results(folder / RESULTS_FILE, document)


register_output("junit.xml", write_junit)
