"""Small CSV tables of named number columns (gauge pairs, reference points): `#` comment lines,
one header line, other columns ignored, every error naming the file and the line."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from host.data import MAX_MAGNITUDE


def read_number_table(path, columns, error, rows_name="data rows", text_column=None):
    """(values (n, len(columns)) float, line number of each row, the `text_column` of each row
    or None when the file has no such column). Raises `error` (an exception class) naming the
    file and the line: missing file or column, a row of the wrong width, a value that is not a
    finite number, no rows."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.startswith("#")]
    if not lines:
        raise error(f"{path}: no header line (expected {','.join(columns)})")
    header_line, header = lines[0]
    names = [name.strip() for name in next(csv.reader([header]))]
    missing = [name for name in columns if name not in names]
    if missing:
        raise error(f"{path}, line {header_line}: missing column(s) {', '.join(missing)} "
                    f"(header: {','.join(names)})")
    indices = [names.index(name) for name in columns]
    text_index = names.index(text_column) if text_column in names else None
    values, numbers, texts = [], [], []
    for number, line in lines[1:]:
        row = next(csv.reader([line]))
        if len(row) != len(names):
            raise error(f"{path}, line {number}: {len(row)} fields, header has {len(names)}")
        parsed = []
        for index, name in zip(indices, columns):
            try:
                value = float(row[index])
            except ValueError:
                raise error(f"{path}, line {number}: {name} {row[index].strip()!r} is not a "
                            "number") from None
            if not np.isfinite(value):
                raise error(f"{path}, line {number}: {name} {row[index].strip()!r} is not a "
                            "finite number")
            if abs(value) > MAX_MAGNITUDE:
                raise error(f"{path}, line {number}: {name} {row[index].strip()!r} is beyond "
                            f"+-{MAX_MAGNITUDE:g} (a typo or a unit error?)")
            parsed.append(value)
        values.append(parsed)
        numbers.append(number)
        if text_index is not None:
            texts.append(row[text_index].strip())
    if not values:
        raise error(f"{path}, line {header_line}: no {rows_name} after the header")
    return np.array(values), numbers, (texts if text_index is not None else None)
