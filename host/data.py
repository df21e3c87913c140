"""Data set CSV files: actuator inputs and the measured shape vector (thesis eq. 2.18-2.19).

Layout: a header line, then one row per sample. Input columns are ``u0..u{N-1}`` (valve digits or
any actuator unit), output columns are the tip coordinates in mm, ``x,y,z`` for one tracked point
or ``x0,y0,z0,...,x{P-1},y{P-1},z{P-1}`` for P points. Any other column (time, sample id,
pressure...) is kept as an extra column and written back on save. Lines starting with ``#`` before
the header are comments (e.g. the tracker frame) and are kept too. A UTF-8 byte-order mark (what
spreadsheet programs write) is ignored.

Input unit: the comment line ``# units: digits`` (or ``steps``, ``mm``) says what the inputs are;
a caller (the ``--input-units`` flag) may override it, and nothing is assumed when neither says:
whole numbers may be valve digits, motor steps or a 3-level grid of lengths. ``digits`` are
valve set-points (whole numbers 0-255, the only unit with a pressure: eq. 4.1 gives Pa),
``steps`` motor steps (whole numbers), ``mm`` lengths. `input_unit_label`, `input_unit_to_pa`
and `whole_number_unit` are what every command reports and writes from it.

Every problem raises `DataError` naming the file and the 1-based line of the CSV.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from host.learn.limits import MAX_INPUTS, MAX_POINTS
_INPUT_NAME = re.compile(r"u(\d+)\Z")
_OUTPUT_NAME = re.compile(r"([xyz])(\d*)\Z")
_UNITS_COMMENT = re.compile(r"units\s*:\s*(.*?)\s*\Z", re.IGNORECASE)

INPUT_UNITS = ("digits", "steps", "mm")
WHOLE_NUMBER_UNITS = ("digits", "steps")
MAX_DIGIT = 255  # 8-bit valve set-points (TLC5628)
# Every number a data set, a targets file or a small table carries is an input or a position in
# mm: anything beyond a kilometre is a typo or a unit error, and values near the float range
# overflow the fit (1e308 hung numpy's pinv; 1e200 failed only when the model was stored).
MAX_MAGNITUDE = 1e6
BYTE_ORDER_MARK = "\ufeff"


class DataError(ValueError):
    """A data set file that cannot be used; the message names the file and the line."""

    def __init__(self, source, line: int | None, message: str):
        self.source = str(source)
        self.line = line
        where = f"{self.source}, line {line}" if line is not None else self.source
        super().__init__(f"{where}: {message}")


@dataclass
class Dataset:
    """A data set; `input_unit` is one of INPUT_UNITS or None (not said, see module doc).

    `integer_inputs` records that every input value is a whole number (as read); it says
    nothing about the unit."""

    inputs: np.ndarray
    outputs: np.ndarray
    input_names: list[str]
    output_names: list[str]
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    integer_inputs: bool = False
    source: str | None = None
    comments: list[str] = field(default_factory=list)
    column_order: list[str] | None = None
    input_unit: str | None = None

    @property
    def n_inputs(self) -> int:
        return self.inputs.shape[1]

    @property
    def n_points(self) -> int:
        return self.outputs.shape[1] // 3

    def __len__(self) -> int:
        return self.inputs.shape[0]


def input_names(n_inputs: int) -> list[str]:
    return [f"u{i}" for i in range(n_inputs)]


def output_names(n_points: int) -> list[str]:
    if n_points == 1:
        return ["x", "y", "z"]
    return [f"{axis}{p}" for p in range(n_points) for axis in "xyz"]


COLUMN_SETS = ("both", "inputs", "outputs")


# ----------------------------------------------------------------------------- input units
def check_input_unit(unit, where: str = "input unit") -> str | None:
    """`unit` if it is one of INPUT_UNITS (or None); ValueError naming `where` otherwise."""
    if unit is None or unit in INPUT_UNITS:
        return unit
    raise ValueError(f"{where}: {unit!r} is not one of {', '.join(INPUT_UNITS)}")


def input_unit_label(unit: str | None) -> str:
    """What inverse errors and inputs are reported in: the unit, or "input units"."""
    return check_input_unit(unit) or "input units"


def input_unit_to_pa(unit: str | None) -> float | None:
    """Pa per input unit for valve digits (slope of eq. 4.1); None for every other unit."""
    if check_input_unit(unit) != "digits":
        return None
    from host.calibration import THESIS_LINE

    return float(THESIS_LINE.span_to_pa(1.0))


def whole_number_unit(unit: str | None) -> bool:
    """Inputs in this unit are whole numbers (digits, steps): `host ik` writes integers."""
    return check_input_unit(unit) in WHOLE_NUMBER_UNITS


def _units_from_comments(comment_lines, source: str):
    """(unit, 1-based line) of the ``# units:`` comment, or (None, None); other comments."""
    unit, unit_line, others = None, None, []
    for line, text in comment_lines:
        match = _UNITS_COMMENT.match(text)
        if not match:
            others.append(text)
            continue
        value = match.group(1).lower()
        if value not in INPUT_UNITS:
            raise DataError(source, line, f"units {match.group(1)!r} is not one of "
                            f"{', '.join(INPUT_UNITS)}")
        if unit is not None and value != unit:
            raise DataError(source, line, f"units {value!r} contradicts 'units: {unit}' "
                            f"on line {unit_line}")
        unit, unit_line = value, line
    return unit, unit_line, others


def _check_inputs_in_unit(inputs, names, line_numbers, unit: str, declared_by: str, source: str):
    """Digits are whole numbers 0..255, steps whole numbers: the first row that is not fails."""
    if unit not in WHOLE_NUMBER_UNITS or inputs.size == 0:
        return
    bad = inputs != np.round(inputs)
    what = "a whole number"
    if unit == "digits":
        bad |= (inputs < 0) | (inputs > MAX_DIGIT)
        what = f"a valve digit (whole number 0-{MAX_DIGIT})"
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(source, int(line_numbers[row]),
                        f"column {names[col]!r}: {inputs[row, col]:g} is not {what}, "
                        f"but the inputs are {unit} ({declared_by})")


def _check_header(header: list[str], source: str, line: int, columns: str = "both"):
    names = [name.strip() for name in header]
    seen = set()
    for name in names:
        if name == "":
            raise DataError(source, line, "empty column name in header")
        if name in seen:
            raise DataError(source, line, f"duplicate column name {name!r} in header")
        seen.add(name)

    input_indices = sorted(int(m.group(1)) for m in map(_INPUT_NAME.match, names) if m)
    output_matches = [m for m in map(_OUTPUT_NAME.match, names) if m]
    if columns == "outputs" and not input_indices:
        return names, [], _check_output_names(output_matches, seen, source, line)
    if not input_indices:
        raise DataError(source, line, "no actuator input columns (expected u0, u1, ...)")
    n_inputs = len(input_indices)
    if input_indices != list(range(n_inputs)):
        raise DataError(source, line, f"input columns must be u0..u{n_inputs - 1} without gaps, "
                        f"found {', '.join(f'u{i}' for i in input_indices)}")
    if n_inputs > MAX_INPUTS:
        raise DataError(source, line, f"{n_inputs} input columns; at most {MAX_INPUTS} supported")

    if columns == "inputs" and not output_matches:
        return names, input_names(n_inputs), []
    return names, input_names(n_inputs), _check_output_names(output_matches, seen, source, line)


def _check_output_names(output_matches, seen: set, source: str, line: int) -> list[str]:
    plain = [m for m in output_matches if m.group(2) == ""]
    numbered = [m for m in output_matches if m.group(2) != ""]
    if plain and numbered:
        raise DataError(source, line, "mixes x,y,z with numbered point columns x0,y0,z0,...")
    if not output_matches:
        raise DataError(source, line, "no tip coordinate columns (expected x,y,z or x0,y0,z0,...)")
    if plain:
        n_points = 1
        expected = output_names(1)
    else:
        n_points = 1 + max(int(m.group(2)) for m in numbered)
        if n_points > MAX_POINTS:
            raise DataError(source, line, f"{n_points} tracked points; at most {MAX_POINTS} supported")
        expected = [f"{axis}{p}" for p in range(n_points) for axis in "xyz"]
    missing = [name for name in expected if name not in seen]
    if missing:
        raise DataError(source, line, f"missing tip coordinate column(s): {', '.join(missing)}")
    return expected


def _parse_float_column(column: np.ndarray, name: str, line_numbers: np.ndarray, source: str,
                        finite: bool) -> np.ndarray:
    try:
        values = column.astype(float)
    except ValueError:
        for row, cell in enumerate(column):
            try:
                float(cell)
            except ValueError:
                raise DataError(source, int(line_numbers[row]),
                                f"column {name!r}: {str(cell)!r} is not a number") from None
        raise
    if finite:
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.argmax(bad))
            raise DataError(source, int(line_numbers[row]),
                            f"column {name!r}: {str(column[row])!r} is not a finite number")
        bad = np.abs(values) > MAX_MAGNITUDE
        if bad.any():
            row = int(np.argmax(bad))
            raise DataError(source, int(line_numbers[row]),
                            f"column {name!r}: {str(column[row])!r} is beyond +-{MAX_MAGNITUDE:g} "
                            "(inputs and mm: a typo or a unit error?)")
    return values


def parse_dataset(text: str, source: str = "<string>", min_rows: int = 1,
                  columns: str = "both", input_unit: str | None = None) -> Dataset:
    """Parse CSV text (see module docstring); `source` names the file in error messages.

    `columns` says which column sets the file must have: "both" for a data set, "inputs" for a
    file of actuator inputs only (what `host fk` reads), "outputs" for tip targets only (`host ik`).
    `input_unit` (the ``--input-units`` flag) overrides the file's ``# units:`` line.
    """
    if columns not in COLUMN_SETS:
        raise ValueError(f"columns must be one of {', '.join(COLUMN_SETS)}, got {columns!r}")
    check_input_unit(input_unit, "--input-units")
    if text.startswith(BYTE_ORDER_MARK):
        text = text[len(BYTE_ORDER_MARK):]
    lines = text.splitlines()
    comment_lines = []
    first = 0
    while first < len(lines) and (lines[first].startswith("#") or not lines[first].strip()):
        if lines[first].startswith("#"):
            comment_lines.append((first + 1, lines[first][1:].strip()))
        first += 1
    file_unit, unit_line, comments = _units_from_comments(comment_lines, source)
    if first == len(lines):
        raise DataError(source, 1, "empty file: no header line")
    header_line = first + 1
    reader = csv.reader(io.StringIO("\n".join(lines[first:])))
    header = next(reader)
    names, in_names, out_names = _check_header(header, source, header_line, columns)

    rows, line_numbers = [], []
    for row in reader:
        line = first + reader.line_num
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(names):
            raise DataError(source, line, f"row has {len(row)} fields, header has {len(names)}")
        rows.append(row)
        line_numbers.append(line)
    if len(rows) < min_rows:
        last_line = line_numbers[-1] if line_numbers else header_line
        raise DataError(source, last_line,
                        f"only {len(rows)} data row(s), at least {min_rows} needed")
    if not rows:
        cells = np.empty((0, len(names)), dtype=str)
    else:
        cells = np.char.strip(np.array(rows, dtype=str))
    line_numbers = np.array(line_numbers, dtype=np.int64)
    column = {name: cells[:, i] for i, name in enumerate(names)}

    def numeric(selected):
        if not selected:
            return np.empty((len(rows), 0))
        return np.column_stack([_parse_float_column(column[n], n, line_numbers, source, True)
                                for n in selected])

    inputs = numeric(in_names).reshape(len(rows), len(in_names))
    outputs = numeric(out_names).reshape(len(rows), len(out_names))
    extra = {}
    for name in names:
        if name in in_names or name in out_names:
            continue
        try:
            extra[name] = column[name].astype(float)
        except ValueError:
            extra[name] = column[name]
    unit = input_unit if input_unit is not None else file_unit
    if unit is not None:
        declared_by = (f"--input-units {unit}" if input_unit is not None
                       else f"'# units: {unit}' on line {unit_line}")
        _check_inputs_in_unit(inputs, in_names, line_numbers, unit, declared_by, source)
    integer_inputs = bool(len(rows)) and bool(np.all(inputs == np.round(inputs)))
    return Dataset(inputs=inputs, outputs=outputs, input_names=in_names, output_names=out_names,
                   extra=extra, integer_inputs=integer_inputs, source=source, comments=comments,
                   column_order=names, input_unit=unit)


def load_dataset(path, min_rows: int = 1, columns: str = "both",
                 input_unit: str | None = None) -> Dataset:
    """Read and validate a data set file; raises DataError naming the file and line.

    `columns`, `input_unit`: see `parse_dataset`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(path, None, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, None, "is a folder, not a data file") from None
    except UnicodeDecodeError as error:
        raise DataError(path, None, f"not a UTF-8 text file ({error.reason})") from None
    except OSError as error:
        raise DataError(path, None, f"cannot read file ({error.strerror})") from None
    return parse_dataset(text, source=str(path), min_rows=min_rows, columns=columns,
                         input_unit=input_unit)


def _format_numbers(values: np.ndarray) -> list[str]:
    """Shortest text that reads back to the identical float; integral values without '.0'."""
    out = []
    for value in values.tolist():
        if value == int(value) and abs(value) < 1e15:
            out.append(str(int(value)))
        else:
            out.append(repr(value))
    return out


def save_dataset(dataset: Dataset, path) -> None:
    """Write a data set so that load_dataset reads back identical values and extra columns."""
    n = dataset.inputs.shape[0]
    columns: dict[str, list[str]] = {}
    for i, name in enumerate(dataset.input_names):
        columns[name] = _format_numbers(dataset.inputs[:, i])
    for i, name in enumerate(dataset.output_names):
        columns[name] = _format_numbers(dataset.outputs[:, i])
    for name, values in dataset.extra.items():
        values = np.asarray(values)
        if len(values) != n:
            raise ValueError(f"extra column {name!r} has {len(values)} values, data set has {n} rows")
        columns[name] = (_format_numbers(values.astype(float)) if values.dtype.kind in "fiub"
                         else [str(v) for v in values])
    order = dataset.column_order
    if order is None or sorted(order) != sorted(columns):
        order = list(columns)
    check_input_unit(dataset.input_unit, "data set input_unit")
    buffer = io.StringIO()
    said = [m.group(1).lower() for m in map(_UNITS_COMMENT.match, dataset.comments) if m]
    if dataset.input_unit is not None:
        if any(unit != dataset.input_unit for unit in said):
            raise ValueError(f"the comments say units {said[0]!r}, the data set's input_unit "
                             f"is {dataset.input_unit!r}")
        if not said:
            buffer.write(f"# units: {dataset.input_unit}\n")
    for comment in dataset.comments:
        buffer.write(f"# {comment}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(order)
    writer.writerows(zip(*(columns[name] for name in order)))
    Path(path).write_text(buffer.getvalue(), encoding="utf-8")
