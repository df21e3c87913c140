"""Model file: bit-identical round trip, model id, and rejection of damaged or newer files."""

import json

import numpy as np
import pytest

from host.learn import LocalPolynomialKinematics
from host.model_file import FORMAT_VERSION, ModelFileError, file_sha256, load_model, model_id_of, save_model


@pytest.fixture
def fitted(robot_data):
    inputs, shapes = robot_data
    return LocalPolynomialKinematics(n_clusters=3, order=3, ik_order=2, random_state=2).fit(inputs, shapes)


def test_round_trip_predicts_bit_identically(tmp_path, fitted, robot_data):
    inputs, shapes = robot_data
    path = tmp_path / "model.json"
    data_file = tmp_path / "data.csv"
    data_file.write_text("u0,x,y,z\n")
    model_id = save_model(fitted, path, metadata={"data_file": str(data_file),
                                                  "data_sha256": file_sha256(data_file), "seed": 2,
                                                  "validation_error_mm": 0.05})
    assert len(model_id) == 32 and int(model_id, 16) >= 0
    loaded, metadata = load_model(path)
    assert np.array_equal(loaded.predict(inputs), fitted.predict(inputs))
    for select in ("tree", "min"):
        assert np.array_equal(loaded.inverse(shapes[:200], select=select),
                              fitted.inverse(shapes[:200], select=select))
    assert loaded.get_params() == fitted.get_params()
    assert metadata["seed"] == 2 and metadata["data_sha256"] == file_sha256(data_file)
    assert {"numpy", "scikit-learn", "scipy"} <= set(metadata["library_versions"])
    assert metadata["params"]["ik_order"] == 2 and "date" in metadata
    document = json.loads(path.read_text())
    assert document["model_id"] == model_id == model_id_of(document["model"])


def test_model_id_ignores_metadata_and_follows_content(tmp_path, fitted, robot_data):
    inputs, shapes = robot_data
    first = save_model(fitted, tmp_path / "a.json", metadata={"note": "one"})
    second = save_model(fitted, tmp_path / "b.json", metadata={"note": "two"})
    other = LocalPolynomialKinematics(n_clusters=3, order=2, random_state=2).fit(inputs, shapes)
    assert first == second != save_model(other, tmp_path / "c.json")


def test_truncated_file_rejected(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(ModelFileError, match=r"model\.json: truncated model file"):
        load_model(path)


def test_corrupt_file_rejected(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    path.write_text(path.read_text().replace('"clusters"', '"clusters" ::', 1))
    with pytest.raises(ModelFileError, match=r"model\.json: corrupt model file, invalid JSON at line"):
        load_model(path)
    path.write_text("")
    with pytest.raises(ModelFileError, match="empty model file"):
        load_model(path)
    path.write_text('{"format": "something-else", "version": 1}')
    with pytest.raises(ModelFileError, match="not a model file"):
        load_model(path)


def test_changed_weight_fails_hash_check(tmp_path, fitted):
    path = tmp_path / "model.json"
    model_id = save_model(fitted, path)
    document = json.loads(path.read_text())
    document["model"]["clusters"][0]["forward_weights"][1][0] += 1e-9
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match=f"does not match its id \\(stored {model_id}"):
        load_model(path)


def test_newer_version_rejected(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    document = json.loads(path.read_text())
    document["version"] = FORMAT_VERSION + 1
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match=f"version {FORMAT_VERSION + 1} is newer than this program"):
        load_model(path)


def test_inconsistent_shapes_rejected_even_with_valid_hash(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    document = json.loads(path.read_text())
    document["model"]["clusters"][1]["pinv_matrix"] = [[1.0, 2.0]]
    document["model_id"] = model_id_of(document["model"])
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match=r"cluster 1 'pinv_matrix' has shape \(1, 2\), expected \(3, 3\)"):
        load_model(path)


def test_broken_tree_rejected_even_with_valid_hash(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    document = json.loads(path.read_text())
    document["model"]["tree"]["children_left"][0] = 0  # a loop back to the root
    document["model_id"] = model_id_of(document["model"])
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match="tree arrays are inconsistent with 3 clusters"):
        load_model(path)
    document["model"]["params"] = "nonsense"
    document["model_id"] = model_id_of(document["model"])
    path.write_text(json.dumps(document))
    with pytest.raises(ModelFileError, match="invalid model section"):
        load_model(path)


def test_missing_file_and_unfitted_estimator(tmp_path):
    with pytest.raises(ModelFileError, match="model file not found"):
        load_model(tmp_path / "none.json")
    with pytest.raises(ValueError, match="not fitted"):
        save_model(LocalPolynomialKinematics(), tmp_path / "x.json")
