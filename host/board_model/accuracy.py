"""How far the board's inverse is from the host's, by the model's own account, with no data.

`predicted_accuracy(estimator, image)` draws targets the model says it reaches: random whole
digits inside the model's trained input range, through the model's forward model (seeded, so
the figures repeat). Both inverses answer them, the host's full one and the board's (through
its float32 reference), and the model's forward model scores both answers. Where the board
refines on a polynomial other than the host's (a forward order above 3), or its iterations stop
short, this is how much farther off it lands, as the model predicts it; export-model, flash and
upload print it before anything is flashed or uploaded.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.board_model.image import ModelImage
from host.board_model.reference import BoardReference
from host.learn.estimator import tip_errors

TARGETS = 1000
SEED = 0


@dataclass(frozen=True)
class PredictedAccuracy:
    targets: int
    host_mean_mm: float
    host_max_mm: float
    board_mean_mm: float
    board_max_mm: float

    def lines(self) -> list[str]:
        return [f"model-predicted tip error on {self.targets} targets (random whole digits in the "
                f"trained input range, seed {SEED}, through the model's forward model):",
                f"  host inverse  mean {self.host_mean_mm:.3f} mm, max {self.host_max_mm:.3f} mm",
                f"  board inverse mean {self.board_mean_mm:.3f} mm, max {self.board_max_mm:.3f} mm"]


def model_targets(estimator, count: int = TARGETS, seed: int = SEED) -> np.ndarray:
    """Shape vectors (count, 3) of random whole digits in the model's trained input range."""
    low = np.ceil(estimator.scaling_.input_min)
    high = np.floor(estimator.scaling_.input_max)
    high = np.maximum(high, low)
    digits = np.random.default_rng(seed).integers(low.astype(np.int64), high.astype(np.int64) + 1,
                                                  size=(count, len(low)))
    return estimator.predict(digits.astype(float))


def predicted_accuracy(estimator, image: ModelImage, count: int = TARGETS,
                       seed: int = SEED) -> PredictedAccuracy:
    """Host and board inverse of the same model-reachable targets, scored by the model."""
    targets = model_targets(estimator, count, seed)
    host = estimator.inverse(targets)
    board = BoardReference(image).inverse(targets, np.full(image.channels, 255)).digits
    host_error = tip_errors(targets, estimator.predict(host))
    board_error = tip_errors(targets, estimator.predict(board.astype(float)))
    return PredictedAccuracy(len(targets), float(host_error.mean()), float(host_error.max()),
                             float(board_error.mean()), float(board_error.max()))
