"""CSV tables (recorded profiles, hinge-moment tables): read or refused with one clear line."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from qualify.errors import QualifyError

MAX_TABLE_BYTES = 1 << 30  # a recorded profile of 10^7 rows of 10 columns is about 1 GB


def read_csv_table(path: Path, what: str, error: type[QualifyError]) -> pd.DataFrame:
    """The CSV table at ``path`` (``what`` it is, for messages), or ``error`` naming the
    file and the problem: missing, too large, not UTF-8 text, malformed, or empty."""
    if not path.is_file():
        raise error(f"{path}: {what} not found")
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise error(f"{path}: {size / 1e9:.1f} GB, more than the 1.1 GB a {what} may have")
    try:
        frame = pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise error(f"{path}: empty; expected a header row, then one row per sample") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file; expected a CSV {what}") from None
    except pd.errors.ParserError as exc:
        problem = str(exc).strip().splitlines()[-1].removeprefix("Error tokenizing data. ")
        raise error(f"{path}: not a CSV {what}: {problem}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read it ({exc.strerror})") from None
    if frame.empty:
        raise error(f"{path}: a header row but no data rows")
    return frame


def cell_text(value: object) -> str:
    """A cell of an input file for an error message, cut short."""
    text = repr(value)
    return text if len(text) <= 24 else text[:21] + "..."
