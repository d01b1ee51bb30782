"""Directions of reflected and transmitted rays: mirror law, Snell's law, total internal
reflection."""

import numpy as np

from raytree_core.geometry.rays import basis, reflect, refract


def incoming(theta):
    return np.array([[np.sin(theta), 0.0, -np.cos(theta)]])


def test_01_mirror_reflection():
    for theta in (0.0, 0.3, 1.2, np.pi / 2 - 1e-6):
        r = reflect(incoming(theta), np.array([[0, 0, 1.0]]))
        np.testing.assert_allclose(r[0], [np.sin(theta), 0, np.cos(theta)], atol=1e-15)


def test_02_snell():
    n = np.array([[0, 0, 1.0]])
    for theta, eta in [(0.4, 1 / 1.5), (0.9, 1 / 1.33), (0.2, 1.5), (0.0, 2.0)]:
        t, tir = refract(incoming(theta), n, np.array([eta]))
        assert not tir[0]
        sin_t = eta * np.sin(theta)
        np.testing.assert_allclose(t[0], [sin_t, 0, -np.sqrt(1 - sin_t**2)], atol=1e-15)


def test_03_eta_one_does_not_bend():
    d = incoming(0.77)
    t, tir = refract(d, np.array([[0, 0, 1.0]]), np.array([1.0]))
    np.testing.assert_allclose(t, d, atol=1e-15)
    assert not tir[0]


def test_04_total_internal_reflection_is_flagged_without_nan():
    # leaving glass (eta = 1.5) at 60 degrees: sin_t = 1.3 > 1
    t, tir = refract(incoming(np.radians(60)), np.array([[0, 0, 1.0]]), np.array([1.5]))
    assert tir[0]
    assert np.isfinite(t).all()
    # the critical angle itself counts as total internal reflection
    crit = np.arcsin(1 / 1.5)
    _, tir = refract(incoming(crit + 1e-12), np.array([[0, 0, 1.0]]), np.array([1.5]))
    assert tir[0]


def test_05_basis_is_orthonormal_for_every_direction(rng):
    d = rng.normal(size=(1000, 3))
    d[:4] = [[0, 0, 1], [0, 0, -1], [1e-300, 0, -1], [0, 1, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u, w = basis(d)
    for a, b in [(u, w), (u, d), (w, d)]:
        np.testing.assert_allclose((a * b).sum(axis=1), 0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1, atol=1e-15)
