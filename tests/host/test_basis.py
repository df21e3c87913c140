"""Monomial basis: term counts (eq. 2.40-2.41), coefficients (eq. 2.29), Jacobian, conditioning."""

from math import comb, factorial

import numpy as np
import pytest
from numpy.polynomial import chebyshev

from host.learn.basis import InputScaling, MonomialBasis, coefficients, exponents, fit_weights, n_terms


@pytest.mark.parametrize("n_inputs", range(1, 10))
@pytest.mark.parametrize("order", [1, 2, 3, 5, 14])
def test_term_count_follows_eq_2_41(n_inputs, order):
    expected = 1 + sum(comb(n_inputs + i - 1, i) for i in range(1, order + 1))
    assert n_terms(n_inputs, order) == expected
    if n_inputs <= 4 or order <= 5:
        table = exponents(n_inputs, order)
        assert table.shape == (expected, n_inputs)
        assert len({tuple(row) for row in table}) == expected  # every monomial exactly once


def test_known_counts_and_order():
    assert n_terms(3, 3) == 20 and n_terms(3, 1) == 4 and n_terms(1, 14) == 15 and n_terms(3, 14) == 680
    table = exponents(2, 2)
    assert table.tolist() == [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    assert np.all(np.diff(table.sum(axis=1)) >= 0)  # grouped by degree, constant first


def test_coefficients_are_inverse_factorial_products():
    table = exponents(3, 4)
    expected = [1.0 / np.prod([factorial(int(e)) for e in row]) for row in table]
    assert np.allclose(coefficients(3, 4), expected, rtol=0, atol=1e-15)
    x = np.array([[0.3, -0.7, 0.5]])
    basis = MonomialBasis(3, 4)
    manual = [c * np.prod(x[0] ** row) for c, row in zip(expected, table)]
    assert np.allclose(basis(x)[0], manual, rtol=1e-14)
    # eq. 2.29: the degree-d terms sum to (x0 + x1 + x2)^d / d!
    degree = table.sum(axis=1)
    for d in range(5):
        assert np.isclose(basis(x)[0][degree == d].sum(), x.sum() ** d / factorial(d))


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    basis = MonomialBasis(3, 5)
    x = rng.uniform(-1, 1, size=(6, 3))
    values, jac = basis.jacobian(x)
    assert np.array_equal(values, basis(x))
    step = 1e-6
    for j in range(3):
        shift = np.zeros(3)
        shift[j] = step
        numeric = (basis(x + shift) - basis(x - shift)) / (2 * step)
        assert np.allclose(jac[:, :, j], numeric, atol=1e-8)


def test_scaling_maps_training_range_to_unit_box():
    inputs = np.array([[0.0, 10.0, 5.0], [255.0, 20.0, 5.0], [100.0, 15.0, 5.0]])
    scaling = InputScaling.from_data(inputs)
    scaled = scaling.scale(inputs)
    assert np.allclose(scaled[:, :2].min(axis=0), -1) and np.allclose(scaled[:, :2].max(axis=0), 1)
    assert np.all(scaled[:, 2] == 0)  # constant input
    assert np.allclose(scaling.unscale(scaled)[:, :2], inputs[:, :2])


def test_order_14_one_input_recovers_polynomial():
    digits = np.linspace(0, 255, 200)[:, None]
    scaling = InputScaling.from_data(digits)
    truth = lambda u: chebyshev.chebval(scaling.scale(u)[:, 0], [0.5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0])
    basis = MonomialBasis(1, 14)
    weights = fit_weights(basis(scaling.scale(digits)), truth(digits)[:, None])
    fresh = np.random.default_rng(0).uniform(0, 255, size=(500, 1))
    assert np.max(np.abs(basis(scaling.scale(fresh)) @ weights - truth(fresh)[:, None])) < 1e-9
    # the weights themselves: T14 + 0.5 expanded in the 1/d! basis
    monomial = chebyshev.cheb2poly([0.5] + [0] * 13 + [1.0])
    expected = monomial * np.array([float(factorial(k)) for k in range(15)])
    assert np.allclose(weights[:, 0], expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())


def test_order_14_three_inputs_recovers_polynomial():
    axis = np.linspace(0, 255, 16)  # >= 15 distinct values per input for order 14
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    scaling = InputScaling.from_data(grid)

    def truth(u):
        x = scaling.scale(u)
        return (chebyshev.chebval(x[:, 0], [0] * 5 + [1]) * chebyshev.chebval(x[:, 1], [0] * 4 + [1])
                * chebyshev.chebval(x[:, 2], [0] * 5 + [1]) + 0.3 * x[:, 0] - 2.0)[:, None]

    basis = MonomialBasis(3, 14)
    weights = fit_weights(basis(scaling.scale(grid)), truth(grid))
    fresh = np.random.default_rng(1).uniform(0, 255, size=(400, 3))
    assert np.max(np.abs(basis(scaling.scale(fresh)) @ weights - truth(fresh))) < 1e-7


@pytest.mark.parametrize("n_inputs, order", [(0, 2), (10, 2), (2, 15), (2, -1)])
def test_invalid_basis_sizes_rejected(n_inputs, order):
    with pytest.raises(ValueError, match="must be"):
        MonomialBasis(n_inputs, order)


def test_chunked_evaluation_matches_single_pass(monkeypatch):
    from host.learn import basis as basis_module

    x = np.random.default_rng(5).uniform(-1, 1, size=(37, 4))
    basis = MonomialBasis(4, 3)
    whole = basis(x), *basis.jacobian(x)
    monkeypatch.setattr(basis_module, "CHUNK_VALUES", 100)  # forces many small chunks
    chunked = basis(x), *basis.jacobian(x)
    assert all(np.array_equal(a, b) for a, b in zip(whole, chunked))
