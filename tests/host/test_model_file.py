"""Model file: bit-identical round trip of every parameter, model id, version-1 files, and
rejection of damaged or newer files."""

import json
from pathlib import Path

import numpy as np
import pytest

from host.learn import LocalPolynomialKinematics
from host.model_file import FORMAT_VERSION, ModelFileError, file_sha256, load_model, model_id_of, save_model

from synthetic_robot import robot_samples

VERSION_1_FILE = Path(__file__).parent / "data" / "model_v1.json"

# A value other than the default for every constructor parameter (the test below checks that
# this covers them all, so a parameter added later must be added here).
NON_DEFAULT = {"n_clusters": 3, "order": 4, "ik_order": 2, "select": "min", "neighbourhood": True,
               "ik_solver": "slsqp", "output_clamp": "extrapolation", "random_state": 2,
               "n_candidates": 3, "refine": True, "quantize": True, "refine_iterations": 6}


@pytest.fixture(scope="module")
def fitted():
    inputs, shapes = robot_samples()  # the tests only read the fitted model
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


def test_every_parameter_non_default_round_trips_and_predicts_bit_identically(tmp_path, robot_data):
    defaults = LocalPolynomialKinematics().get_params()
    assert set(NON_DEFAULT) == set(defaults)
    assert all(NON_DEFAULT[name] != defaults[name] for name in defaults)
    inputs, shapes = robot_data
    model = LocalPolynomialKinematics(**NON_DEFAULT).fit(inputs, shapes)
    save_model(model, tmp_path / "model.json")
    loaded, _ = load_model(tmp_path / "model.json")
    assert loaded.get_params() == model.get_params() == NON_DEFAULT
    # outside the trained inputs (where "extrapolation" clamps) and inside (where it does not,
    # and "bounds" would): a model that lost output_clamp predicts differently here
    probe = np.vstack([inputs[:300], [[300.0, -40.0, 10.0], [-60.0, 260.0, 300.0]]])
    assert np.array_equal(loaded.predict(probe), model.predict(probe))
    as_bounds = LocalPolynomialKinematics.from_dict(dict(model.to_dict(), params=dict(
        NON_DEFAULT, output_clamp="bounds")))
    assert not np.array_equal(as_bounds.predict(probe), model.predict(probe))
    targets = shapes[:10]
    assert np.array_equal(loaded.inverse(targets), model.inverse(targets))  # slsqp, min selection
    for name in ("k_min_", "ik_order_", "n_inputs_", "n_features_in_", "n_points_"):
        assert getattr(loaded, name) == getattr(model, name), name
    assert [c.n_samples for c in loaded.clusters_] == [c.n_samples for c in model.clusters_]
    assert sum(c.n_samples for c in model.clusters_) > len(inputs)  # neighbourhood overlap


@pytest.mark.parametrize("name", sorted(NON_DEFAULT))
def test_models_that_differ_in_one_parameter_have_different_ids(name, robot_data):
    inputs, shapes = robot_data
    inputs, shapes = inputs[:400], shapes[:400]
    base = dict(NON_DEFAULT, ik_solver="batched")  # any base: each parameter is changed from it
    other = dict(base, **{name: LocalPolynomialKinematics().get_params()[name]})
    if name == "ik_solver":
        other["ik_solver"] = "slsqp"
    first = LocalPolynomialKinematics(**base).fit(inputs, shapes)
    second = LocalPolynomialKinematics(**other).fit(inputs, shapes)
    assert model_id_of(first.to_dict()) != model_id_of(second.to_dict())


def test_estimator_to_dict_from_dict_is_plain_json_and_predicts_identically(fitted, robot_data):
    inputs, shapes = robot_data
    content = json.loads(json.dumps(fitted.to_dict()))
    assert set(content) == {"params", "n_points", "scaling", "centroids", "clusters", "tree"}
    assert set(content["scaling"]) == {"input_min", "input_max"}
    assert set(content["clusters"][0]) == {"input_min", "input_max", "output_min", "output_max",
                                           "forward_weights", "inverse_weights", "pinv_matrix",
                                           "pinv_offset", "n_samples"}
    again = LocalPolynomialKinematics.from_dict(content)
    assert np.array_equal(again.predict(inputs), fitted.predict(inputs))
    assert np.array_equal(again.inverse(shapes[:100]), fitted.inverse(shapes[:100]))
    assert again.to_dict() == content
    with pytest.raises(ValueError, match="random_state=.*cannot be stored"):
        LocalPolynomialKinematics(random_state=np.random.RandomState(0)).fit(inputs, shapes).to_dict()


def test_version_1_file_is_still_read_with_its_id_and_predictions():
    # Written by the version-1 writer (see its metadata note): scaling at the top level, no
    # output_clamp, derived n_inputs / ik_order / k_min stored.
    document = json.loads(VERSION_1_FILE.read_text())
    assert document["version"] == 1 and "output_clamp" not in document["model"]["params"]
    model, metadata = load_model(VERSION_1_FILE)
    # what version 1 stored, and the defaults of everything added since
    assert model.get_params() == {"n_clusters": 2, "order": 2, "ik_order": 3, "select": "min",
                                  "neighbourhood": False, "ik_solver": "batched",
                                  "output_clamp": "bounds", "random_state": 5, "n_candidates": 1,
                                  "refine": False, "quantize": False, "refine_iterations": 2}
    assert np.array_equal(model.predict(np.array(metadata["probe_inputs"])),
                          np.array(metadata["probe_predictions"]))
    # The inverse is iterative float64 (LAPACK underneath): its last bits follow the numpy and
    # BLAS build, not the file, so it is compared to well below a micro-digit.
    np.testing.assert_allclose(model.inverse(np.array(metadata["probe_targets"])),
                               np.array(metadata["probe_inverse"]), rtol=0, atol=1e-9)
    assert model.k_min_ == document["model"]["k_min"] and model.ik_order_ == 3
    assert model_id_of(document["model"]) == document["model_id"] == "4ee878dd3e360557d5ba564d1becf239"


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


def test_non_finite_numbers_are_refused(tmp_path, fitted):
    path = tmp_path / "model.json"
    save_model(fitted, path)
    path.write_text(path.read_text().replace('"output_min": [', '"output_min": [NaN, ', 1))
    with pytest.raises(ModelFileError, match=r"model\.json: corrupt model file, NaN at line \d+ "
                                             r"column \d+ is not a finite number"):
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
    with pytest.raises(ModelFileError, match="invalid model section: model 'params' is not a JSON object"):
        load_model(path)


def _tampered(tmp_path, fitted, change):
    """A model file whose content `change` altered, with a recomputed (valid) id."""
    path = tmp_path / "model.json"
    save_model(fitted, path)
    document = json.loads(path.read_text())
    change(document["model"])
    document["model_id"] = model_id_of(document["model"])
    path.write_text(json.dumps(document))
    return path


def _set(*keys, value):
    def change(section):
        for key in keys[:-1]:
            section = section[key]
        section[keys[-1]] = value
    return change


@pytest.mark.parametrize("change, message", [
    (_set("params", "colour", value="red"), "model 'params' has unknown parameter(s) 'colour'"),
    (_set("params", "output_clamp", value="never"), "model 'params': output_clamp must be one of"),
    (_set("params", "random_state", value="x"), "random_state must be an integer or null"),
    (_set("tree", "extra", value=[1]), "tree has unknown field(s) 'extra'"),
    (_set("clusters", 0, "n_samples", value=1.5), "cluster 0 'n_samples' is not an integer value"),
    (_set("tree", "feature", 0, value=0.5), "tree 'feature' is not an integer array"),
    (_set("clusters", 1, "forward_weights", value=[[1.0], [1.0, 2.0]]),
     "cluster 1 'forward_weights' is not a numeric array"),
    (_set("scaling", "input_max", value=[-1.0, -1.0, -1.0]), "scaling 'input_max' lies below 'input_min'"),
    (_set("centroids", value=[[0.0, 0.0, 0.0]]), "model 'centroids' has shape (1, 3), expected (3, 3)"),
    (lambda m: m["clusters"].pop(), "model 'clusters' must be a list of 3 clusters"),
    (lambda m: m.pop("tree"), "model is missing 'tree'"),
    (_set("n_points", value=0), "model 'n_points' must be 1..20"),
])
def test_damaged_content_with_a_valid_id_is_refused_naming_the_part(tmp_path, fitted, change, message):
    path = _tampered(tmp_path, fitted, change)
    with pytest.raises(ModelFileError) as caught:
        load_model(path)
    assert str(caught.value).startswith(f"{path}: invalid model section")
    assert message in str(caught.value)


def test_missing_file_and_unfitted_estimator(tmp_path):
    with pytest.raises(ModelFileError, match="model file not found"):
        load_model(tmp_path / "none.json")
    with pytest.raises(ValueError, match="not fitted"):
        save_model(LocalPolynomialKinematics(), tmp_path / "x.json")
