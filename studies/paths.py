"""Where foldq reads and writes.

Rule: every relative path a user gives (command line, TOML file, API) is taken relative to the
**working directory**, and the defaults are under the working directory too:

* outputs: ``./foldq-results/<study>/`` (:func:`default_out`);
* run store: ``./.foldq-runs/foldq.sqlite`` (:func:`default_store`).

Nothing is written inside the installed package or into the checkout's shipped ``results/``
unless it is asked for explicitly; ``make report`` is the one command that writes
``results/`` (it passes ``--results results --store .runs/foldq.sqlite``).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PACKAGE_DIR", "CONFIG_DIR", "DATA_DIR", "OUT_DIRNAME", "STORE_DIRNAME",
           "resolve", "default_out", "default_store", "main_out"]

#: The installed ``foldq.studies`` folder (read-only data: bundled configs and CSVs).
PACKAGE_DIR = Path(__file__).resolve().parent
#: Bundled study configs (``foldq study uq_fold`` finds ``uq_fold.toml`` here).
CONFIG_DIR = PACKAGE_DIR / "configs"
#: Bundled data files (``paper_samples.csv``).
DATA_DIR = PACKAGE_DIR / "data"
#: Default output folder name under the working directory.
OUT_DIRNAME = "foldq-results"
#: Default run-store folder name under the working directory.
STORE_DIRNAME = ".foldq-runs"


def resolve(path: str | os.PathLike[str], base: Path | None = None) -> Path:
    """``path`` made absolute: ``~`` expanded, relative paths against ``base`` (default cwd)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    return ((base if base is not None else Path.cwd()) / p).resolve()


def default_out(study: str) -> Path:
    """Default output folder of ``study``: ``./foldq-results/<study>`` (absolute)."""
    return resolve(Path(OUT_DIRNAME) / study)


def main_out(description: str, filename: str, argv: list[str] | None = None) -> Path:
    """The output file of a study module's ``__main__``: ``--out DIR`` (relative to the
    working directory; default ``./foldq-results``) joined with ``filename``.

    ``make bench`` passes ``--out results`` (the one place that writes the shipped results).
    """
    import argparse

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=OUT_DIRNAME,
                    help=f"output folder (default ./{OUT_DIRNAME}); writes {filename} there")
    return resolve(ap.parse_args(argv).out) / filename


def default_store() -> Path:
    """Default run store: ``./.foldq-runs/foldq.sqlite`` (absolute)."""
    return resolve(Path(STORE_DIRNAME) / "foldq.sqlite")
