"""One model path: a host model -> its board image -> the board (the same C++ the Due runs,
through model_eval and over the virtual Due's pty) answers exactly what the host's float32
reference computes; uploads are chunked, checked and atomic, survive resets only when
persisted, and a failed, interrupted or power-cut upload leaves the old model running."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from build_required import missing

from host.board_model import BoardLimits, BoardReference, ExportError, build_image
from host.learn import LocalPolynomialKinematics
from host.rig import rig_pb2
from host.rig.client import RigClient
from host.rig.errors import RigError
from host.rig.virtual_due import VirtualDue
from host.sim import PneumaticModule

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "build" / "firmware" / "tools"
RECORD = np.dtype([("cluster", "u1"), ("digits", "u1", (3,)), ("clamped", "u1"), ("predicted", "<f4")])


@pytest.fixture(scope="module")
def module_data():
    rng = np.random.default_rng(3)
    digits = rng.integers(0, 83, size=(6000, 3)).astype(float)
    return digits, PneumaticModule().tip(digits) + rng.normal(0, 0.7, size=digits.shape)


@pytest.fixture(scope="module")
def models(module_data):
    digits, tips = module_data
    make = lambda **kw: LocalPolynomialKinematics(random_state=0, **kw).fit(digits, tips)  # noqa: E731
    return {"14 clusters, 4 candidates, quantize": make(n_clusters=14, order=3, n_candidates=4, quantize=True),
            "1 cluster, rounding": make(n_clusters=1, order=3),
            "minimum error over 4 clusters": make(n_clusters=4, order=2, select="min", quantize=True,
                                                  refine_iterations=5),
            "order 4 (order-1 inverse on board)": make(n_clusters=4, order=4)}


def board_eval(image, targets, limits, tmp_path, binary="model_eval"):
    tool = TOOLS / binary
    if not tool.is_file():
        missing(f"{tool} not built (make firmware)")
    path = tmp_path / "image.bin"
    path.write_bytes(image.data)
    done = subprocess.run([str(tool), str(path), *map(str, limits)],
                          input=np.ascontiguousarray(targets, dtype=np.float32).tobytes(),
                          capture_output=True, timeout=300)
    assert done.returncode == 0 and not done.stderr, done.stderr.decode()[-3000:]
    return np.frombuffer(done.stdout, dtype=RECORD)


def test_the_exporter_knows_the_firmware_limits():
    config = (ROOT / "firmware/lib/rig_core/include/rig/config.hpp").read_text()
    value = lambda name: int(re.search(rf"{name} = (\d+)", config).group(1))  # noqa: E731
    limits = BoardLimits()
    assert limits.channels == value("kMaxChannels") and limits.clusters == value("kMaxModelClusters")
    assert limits.refine_order == value("kMaxRefineOrder") and limits.candidates == value("kMaxCandidates")
    assert limits.iterations == value("kMaxRefineIterations")
    assert limits.quantize_channels == value("kMaxQuantizeChannels")
    assert limits.capacity == value("kModelSlotPages") * value("kFlashPageSize")
    image_header = (ROOT / "firmware/lib/rig_core/include/rig/model_image.hpp").read_text()
    assert limits.leaves == int(re.search(r"kLeftIsNext = (0x[0-9A-F]+)", image_header).group(1), 16)


def test_models_beyond_the_board_are_refused_naming_the_limit(models):
    model = models["14 clusters, 4 candidates, quantize"]
    with pytest.raises(ExportError, match="14 clusters; the board holds at most 8"):
        build_image(model, bytes(16), BoardLimits(clusters=8))
    with pytest.raises(ExportError, match="image is .* bytes; the board holds at most 2000"):
        build_image(model, bytes(16), BoardLimits(capacity=2000))
    nine = LocalPolynomialKinematics(order=1).fit(np.random.default_rng(0).uniform(0, 82, (300, 9)),
                                                  np.random.default_rng(1).normal(size=(300, 3)))
    with pytest.raises(ExportError, match="9 actuator inputs; the board drives at most 8 DAC channels"):
        build_image(nine, bytes(16))
    image = build_image(models["order 4 (order-1 inverse on board)"], bytes(16))
    assert image.refine_order == 0 and any("ik_order 4 is above it too" in n for n in image.notes)


def test_the_anchor_grids_thin_out_to_fit_the_board(models):
    model = models["14 clusters, 4 candidates, quantize"]
    image = build_image(model, bytes(16))
    # 12 digits apart at most: every step within 6 digits, every cluster's corners among them
    assert image.anchor_count > 0 and image.anchor_steps.max() <= 6
    assert any("anchor" in note for note in image.notes)
    per_cluster = np.diff(image.anchor_starts.astype(int))
    assert per_cluster.max() <= 1024 and image.anchor_count <= 4096
    for k in range(image.clusters):
        digits = image.anchor_digits[image.anchor_starts[k]:image.anchor_starts[k + 1]]
        assert np.array_equal(digits.min(axis=0), np.ceil(image.lower[k]))
        assert np.array_equal(digits.max(axis=0), np.floor(image.upper[k]))
    # a slot that holds the rest but not a 12-digit grid gets a coarser one, or none
    smaller = build_image(model, bytes(16), BoardLimits(capacity=len(image.data) - 4))
    assert 0 < smaller.anchor_count < image.anchor_count and smaller.anchor_steps.max() > 6
    no_records = len(image.data) - image.part_sizes()["anchors"] + 32 + 4 * 14 * 3  # starts, steps
    without = build_image(model, bytes(16), BoardLimits(capacity=no_records + 100))
    assert without.anchor_count == 0 and any("no anchors" in note for note in without.notes)
    # an order-1 refinement polynomial is inverted by its order-1 inverse: no anchors, no steps
    linear = LocalPolynomialKinematics(n_clusters=2, order=1, n_candidates=2, random_state=0,
                                       refine_iterations=2).fit(*module_digits_and_tips())
    first = build_image(linear, bytes(16))
    assert first.refine_order == 1 and first.refine_iterations == 0 and first.anchor_count == 0


def module_digits_and_tips():
    digits = np.random.default_rng(7).integers(0, 83, size=(500, 3)).astype(float)
    return digits, PneumaticModule().tip(digits)


@pytest.mark.parametrize("name", ["14 clusters, 4 candidates, quantize", "1 cluster, rounding",
                                  "minimum error over 4 clusters", "order 4 (order-1 inverse on board)"])
def test_the_board_answers_exactly_what_the_host_reference_computes(models, name, tmp_path):
    # 10,000 targets: reachable ones, noisy ones around them and far outside the workspace
    rng = np.random.default_rng(4)
    tips = PneumaticModule().tip(rng.uniform(0, 82, size=(8000, 3)))
    targets = np.vstack([tips[:6000], tips[6000:] + rng.normal(0, 5, size=(2000, 3)),
                         rng.uniform(-300, 300, size=(2000, 3))])
    image = build_image(models[name], bytes(16))
    limits = (82, 60, 82)
    board = board_eval(image, targets, limits, tmp_path)
    reference = BoardReference(image).inverse(targets, limits)
    assert len(board) == 10000
    assert np.array_equal(board["digits"], reference.digits), "digits differ"
    assert np.array_equal(board["cluster"], reference.cluster)
    assert np.array_equal(board["clamped"].astype(bool), reference.clamped)
    same = (board["predicted"] == reference.predicted_error_mm) | (
        np.isnan(board["predicted"]) & np.isnan(reference.predicted_error_mm))
    assert np.all(same), "predicted errors differ"
    if image.refine_order:  # (the order-1 path leaves the limits to the safety supervisor)
        assert np.all(board["digits"].max(axis=0) <= limits)


@pytest.mark.parametrize("clusters, candidates", [(4, 2), (14, 4)])
def test_the_board_inverse_reaches_what_the_host_inverse_reaches(module_data, clusters, candidates):
    # float64 batched solver vs the board's float32 numerics: compared in tip error, not digits,
    # on reachable targets, in the mean and in the tail (the 99th percentile). Judging each
    # candidate by its own polynomial let solutions that left their cluster's region win:
    # 4 clusters were 12 % worse in the mean, twice as bad at the 99th percentile.
    digits, tips = module_data
    model = LocalPolynomialKinematics(n_clusters=clusters, order=3, n_candidates=candidates,
                                      quantize=True, random_state=0).fit(digits, tips)
    robot = PneumaticModule()
    targets = robot.tip(np.random.default_rng(5).uniform(5, 77, size=(400, 3)))
    board = BoardReference(build_image(model, bytes(16))).inverse(targets, (82, 82, 82)).digits
    host = np.clip(model.inverse(targets), 0, 82)
    board_error = np.linalg.norm(robot.tip(board.astype(float)) - targets, axis=1)
    host_error = np.linalg.norm(robot.tip(host) - targets, axis=1)
    assert board_error.mean() <= 1.05 * host_error.mean(), (board_error.mean(), host_error.mean())
    assert np.percentile(board_error, 99) <= 1.15 * np.percentile(host_error, 99)


def test_adversarial_targets_give_bounded_digits_under_ubsan(models, tmp_path):
    rng = np.random.default_rng(6)
    n = 100_000
    magnitude = 10.0 ** rng.uniform(-40, 38.5, size=(n, 3))
    targets = np.sign(rng.normal(size=(n, 3))) * magnitude
    targets[::7] = rng.uniform(-1e4, 1e4, size=targets[::7].shape)
    targets[::11] = np.float32(3.4028235e38) * np.sign(rng.normal(size=targets[::11].shape))
    targets = targets.astype(np.float32)
    assert np.all(np.isfinite(targets))  # non-finite targets never reach the model (ERR_INVALID)
    limits = (82, 40, 0)
    image = build_image(models["14 clusters, 4 candidates, quantize"], bytes(16))
    board = board_eval(image, targets, limits, tmp_path, binary="model_eval_ubsan")
    assert len(board) == n and np.all(board["digits"].max(axis=0) <= limits)
    far = np.abs(targets).max(axis=1) > 1e4
    assert board["clamped"][far].all()


# ------------------------------------------------------------------ over the virtual Due

def upload_chunks(client, image, persist=False, stop_after=None, corrupt_chunk=None):
    """ModelBegin + chunks (optionally stopping or corrupting one) without the commit."""
    data = image.data
    client.request("model_begin", rig_pb2.ModelBegin(length=len(data), crc32=zlib.crc32(data),
                                                     model_id=image.model_id, persist=persist))
    for number, offset in enumerate(range(0, len(data), 256)):
        if number == stop_after:
            return
        chunk = data[offset:offset + 256]
        crc = zlib.crc32(chunk) ^ (1 if number == corrupt_chunk else 0)
        client.request("model_chunk", rig_pb2.ModelChunk(offset=offset, data=chunk, crc32=crc))


def model_id_of(client):
    return client.info().model_id


def test_an_uploaded_model_answers_like_the_reference_and_reports_itself(rig, models):
    image = build_image(models["14 clusters, 4 candidates, quantize"], bytes(range(16)))
    client = rig.client
    compiled_in = model_id_of(client)
    started = time.monotonic()
    info = client.upload_model(image.data, image.model_id)
    print(f"upload of {len(image.data)} bytes: {time.monotonic() - started:.3f} s")
    assert info.model_id == image.model_id and info.model_origin == rig_pb2.MODEL_UPLOADED
    assert info.model_candidates == 4 and info.model_refine_order == 3 and info.model_quantize
    assert info.model_clusters == 14 and info.model_tree_nodes == image.tree_node_count
    targets = PneumaticModule().tip(np.random.default_rng(7).uniform(0, 82, size=(300, 3)))
    expected = BoardReference(image).inverse(targets.astype(np.float32), list(info.max_digit))
    for i, target in enumerate(targets.astype(np.float32)):
        answer = client.set_target(*map(float, target))
        assert list(answer.digits) == expected.digits[i].tolist(), i
        assert answer.cluster == expected.cluster[i] and answer.clamped == expected.clamped[i]
        assert np.float32(answer.predicted_error_mm) == expected.predicted_error_mm[i]
    assert client.revert_model().model_id == compiled_in


def test_failed_uploads_leave_the_old_model_running(rig, models):
    client = rig.client
    old = model_id_of(client)
    image = build_image(models["14 clusters, 4 candidates, quantize"], bytes(range(16)))
    with pytest.raises(RigError) as caught:  # a chunk damaged on the way
        upload_chunks(client, image, corrupt_chunk=3)
    assert caught.value.code == rig_pb2.ERR_MODEL_REJECTED
    assert caught.value.model_check == rig_pb2.MODEL_CHECK_CHUNK_CRC
    assert "chunk" in str(caught.value)
    with pytest.raises(RigError) as caught:  # commit before the last chunk
        upload_chunks(client, image, stop_after=5)
        client.request("model_commit", rig_pb2.ModelCommit())
    assert caught.value.model_check == rig_pb2.MODEL_CHECK_INCOMPLETE
    # trained up to digit 82, the board limited to 60: trained for another configuration
    client.set_limits(max_digit=[60, 60, 60])
    with pytest.raises(RigError) as caught:
        client.upload_model(image.data, image.model_id)
    assert caught.value.model_check == rig_pb2.MODEL_CHECK_LIMITS
    client.set_limits(max_digit=[82, 82, 82])
    assert model_id_of(client) == old


def test_an_upload_cut_off_by_the_host_going_away_changes_nothing(start_rig, models):
    rig = start_rig(connect=False)
    image = build_image(models["14 clusters, 4 candidates, quantize"], bytes(range(16)))
    with RigClient(rig.due.pty_path) as first:
        old = model_id_of(first)
        upload_chunks(first, image, stop_after=10)
    # the host went away mid-upload (its port closed); the next one finds the old model
    with RigClient(rig.due.pty_path) as second:
        assert model_id_of(second) == old
        assert second.upload_model(image.data, image.model_id).model_id == image.model_id


def test_a_persisted_model_survives_resets_and_a_power_cut_keeps_the_old_one(virtual_due_binary,
                                                                            tmp_path, models):
    store = tmp_path / "flash.bin"
    first = build_image(models["1 cluster, rounding"], bytes([1] * 16))
    second = build_image(models["14 clusters, 4 candidates, quantize"], bytes([2] * 16))

    def board():
        return VirtualDue(binary=virtual_due_binary, store=store, max_runtime_s=60)

    with board() as due, RigClient(due.pty_path) as client:
        assert client.upload_model(first.data, first.model_id, persist=True).model_origin == \
            rig_pb2.MODEL_PERSISTED
    with board() as due:
        client = RigClient(due.pty_path)
        info = client.info()
        assert info.model_id == first.model_id and info.model_origin == rig_pb2.MODEL_PERSISTED
        upload_chunks(client, second, persist=True, stop_after=20)
        os.killpg(due._process.pid, signal.SIGKILL)  # the power goes mid-upload
        due._process.wait()
        client.close()
    with board() as due, RigClient(due.pty_path) as client:
        info = client.info()
        assert info.model_id == first.model_id and info.model_origin == rig_pb2.MODEL_PERSISTED
        client.revert_model()
    with board() as due, RigClient(due.pty_path) as client:
        assert client.info().model_origin == rig_pb2.MODEL_COMPILED_IN
