"""Data set files: parsing, round trip and every validation error naming file and line."""

import numpy as np
import pytest

from host.data import DataError, Dataset, load_dataset, save_dataset


def write(tmp_path, text, name="samples.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_loads_single_point_with_extra_columns(tmp_path):
    path = write(tmp_path, "# frame: tracker\nt,u0,u1,u2,x,y,z,note\n"
                           "0.5,1,2,3,1.5,2.5,3.5,a\n1.0,4,5,6,4.5,5.5,6.5,b\n")
    data = load_dataset(path)
    assert data.inputs.tolist() == [[1, 2, 3], [4, 5, 6]]
    assert data.outputs.tolist() == [[1.5, 2.5, 3.5], [4.5, 5.5, 6.5]]
    assert data.n_inputs == 3 and data.n_points == 1 and data.integer_inputs
    assert data.extra["t"].tolist() == [0.5, 1.0] and data.extra["note"].tolist() == ["a", "b"]
    assert data.comments == ["frame: tracker"] and data.source == str(path)


def test_multi_point_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    names = [f"{a}{p}" for p in range(4) for a in "xyz"]
    original = Dataset(inputs=rng.random((5, 2)) * 255, outputs=rng.normal(size=(5, 12)) * 1e3,
                       input_names=["u0", "u1"], output_names=names,
                       extra={"sample": np.arange(5.0), "tag": np.array(list("abcde"))})
    path = tmp_path / "out.csv"
    save_dataset(original, path)
    back = load_dataset(path)
    assert np.array_equal(back.inputs, original.inputs)
    assert np.array_equal(back.outputs, original.outputs)
    assert back.n_points == 4 and not back.integer_inputs
    assert back.extra["sample"].tolist() == list(range(5)) and back.extra["tag"].tolist() == list("abcde")
    save_dataset(back, tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_text() == path.read_text()


@pytest.mark.parametrize("text, line, words", [
    ("", 1, "empty file"),
    ("u0,u1,x,y,z\n1,2,3,4,5\n1,2,3,oops,5\n", 3, "'oops' is not a number"),
    ("u0,u1,x,y,z\n1,2,3,4,5\n1,nan,3,4,5\n", 3, "not a finite number"),
    ("u0,u1,x,y,z\n1,2,3,4,inf\n", 2, "not a finite number"),
    ("u0,u1,x,y,z\n1,2,3,4,5\n1,2,3,4\n", 3, "row has 4 fields, header has 5"),
    ("u0,u0,x,y,z\n1,2,3,4,5\n", 1, "duplicate column name 'u0'"),
    ("u0,u2,x,y,z\n1,2,3,4,5\n", 1, "without gaps"),
    ("a,b,x,y,z\n1,2,3,4,5\n", 1, "no actuator input columns"),
    ("u0,x,y\n1,2,3\n", 1, "missing tip coordinate column(s): z"),
    ("u0,x0,y0,z0,x2,y2,z2\n1,2,3,4,5,6,7\n", 1, "x1, y1, z1"),
    ("u0,x,y,z,x1,y1,z1\n1,2,3,4,5,6,7\n", 1, "mixes x,y,z"),
    ("u0,u1,u2,u3,u4,u5,u6,u7,u8,u9,x,y,z\n" + ",".join("1" * 13) + "\n", 1, "at most 9"),
    ("u0," + ",".join(f"{a}{p}" for p in range(21) for a in "xyz") + "\n", 1, "at most 20"),
])
def test_validation_errors_name_file_and_line(tmp_path, text, line, words):
    path = write(tmp_path, text, "bad.csv")
    with pytest.raises(DataError) as caught:
        load_dataset(path)
    message = str(caught.value)
    assert message.startswith(f"{path}, line {line}: "), message
    assert words in message
    assert caught.value.line == line


def test_too_few_rows_reports_count_needed(tmp_path):
    path = write(tmp_path, "u0,x,y,z\n1,2,3,4\n2,3,4,5\n")
    with pytest.raises(DataError, match=r"samples\.csv, line 3: only 2 data row\(s\), at least 5 needed"):
        load_dataset(path, min_rows=5)
    assert len(load_dataset(path, min_rows=2)) == 2


def test_missing_file_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="nothere.csv: file not found"):
        load_dataset(tmp_path / "nothere.csv")


def test_blank_lines_skipped_and_line_numbers_stay_true(tmp_path):
    path = write(tmp_path, "u0,x,y,z\n1,2,3,4\n\n2,3,4,x\n")
    with pytest.raises(DataError, match=r"line 4: column 'z': 'x' is not a number"):
        load_dataset(path)
