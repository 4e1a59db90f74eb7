"""Element matrices against the textbook, and FE convergence of a uniform beam to closed forms."""
import numpy as np
import pytest

from plant import elements

E, G, RHO, R = 207e9, 79.3e9, 7850.0, 4.76e-3


def test_beam_matrices_equal_textbook_euler_bernoulli():
    L = 0.0185
    K, M = elements.beam_matrices(L, R, E, G, RHO)
    I = np.pi * R ** 4 / 4
    A = np.pi * R ** 2
    J = np.pi * R ** 4 / 2
    # textbook (Przemieniecki) bending stiffness on (w1, t1, w2, t2), EI/L^3 [12 6L -12 6L; ...]
    kb = E * I / L ** 3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                    [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    mb = RHO * A * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L],
                                       [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
    b = [0, 1, 3, 4]
    t = [2, 5]
    np.testing.assert_allclose(K[np.ix_(b, b)], kb, rtol=1e-14)
    np.testing.assert_allclose(M[np.ix_(b, b)], mb, rtol=1e-14)
    # torsion: GJ/L [1 -1; -1 1], consistent mass rho J L [1/3 1/6; 1/6 1/3]
    np.testing.assert_allclose(K[np.ix_(t, t)], G * J / L * np.array([[1, -1], [-1, 1]]), rtol=1e-14)
    np.testing.assert_allclose(M[np.ix_(t, t)], RHO * J * L * np.array([[1 / 3, 1 / 6], [1 / 6, 1 / 3]]),
                               rtol=1e-14)
    # no bending-torsion coupling
    assert np.all(K[np.ix_(b, t)] == 0) and np.all(M[np.ix_(b, t)] == 0)
    # symmetric, rigid-body modes of a free element: translation, rotation, torsion roll
    assert np.allclose(K, K.T, rtol=0, atol=0)
    rigid = np.array([[1, 0, 0, 1, 0, 0], [-L / 2, 1, 0, L / 2, 1, 0], [0, 0, 1, 0, 0, 1]]).T
    assert np.max(np.abs(K @ rigid)) < 1e-9 * np.max(np.abs(K))


def uniform_beam(n_el, L):
    n = 3 * (n_el + 1)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for e in range(n_el):
        Ke, Me = elements.beam_matrices(L / n_el, R, E, G, RHO)
        idx = np.arange(3 * e, 3 * e + 6)
        K[np.ix_(idx, idx)] += Ke
        M[np.ix_(idx, idx)] += Me
    return K, M


def eig_hz(K, M, keep):
    from scipy.linalg import eigh

    lam = eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)


L_BEAM = 0.2
EI_RHOA = E * (np.pi * R ** 4 / 4) / (RHO * np.pi * R ** 2)


@pytest.mark.parametrize("n_el", [4, 8, 16, 32])
def test_pinned_pinned_bending_converges(n_el):
    K, M = uniform_beam(n_el, L_BEAM)
    n_nodes = n_el + 1
    keep = [3 * i for i in range(1, n_nodes - 1)] + [3 * i + 1 for i in range(n_nodes)]
    f = eig_hz(K, M, sorted(keep))[:3]
    exact = np.array([(k * np.pi / L_BEAM) ** 2 * np.sqrt(EI_RHOA) / (2 * np.pi) for k in (1, 2, 3)])
    err = np.abs(f / exact - 1)
    # cubic Hermite elements converge as h^4; with 32 elements < 0.1 % on the first three modes
    tol = {4: 5e-2, 8: 3e-3, 16: 2e-4, 32: 1e-4}[n_el]
    assert np.all(err < tol), (n_el, err)
    assert np.all(f >= exact * (1 - 1e-12)), "consistent mass FE bounds the frequencies from above"


def test_free_free_bending_and_torsion_converge_with_refinement():
    beta_l = np.array([4.730040745, 7.853204624, 10.99560784])
    exact_b = beta_l ** 2 / L_BEAM ** 2 * np.sqrt(EI_RHOA) / (2 * np.pi)
    exact_t = np.arange(1, 4) * np.pi / L_BEAM * np.sqrt(G / RHO) / (2 * np.pi)
    errs = []
    for n_el in (8, 16, 32, 64, 128):
        K, M = uniform_beam(n_el, L_BEAM)
        nb = [i for i in range(K.shape[0]) if i % 3 != 2]
        nt = [i for i in range(K.shape[0]) if i % 3 == 2]
        fb = eig_hz(K, M, nb)
        ft = eig_hz(K, M, nt)
        assert np.all(fb[:2] < 1e-3 * exact_b[0])  # two rigid modes
        assert ft[0] < 1e-3 * exact_t[0]           # one rigid roll
        errs.append((np.max(np.abs(fb[2:5] / exact_b - 1)), np.max(np.abs(ft[1:4] / exact_t - 1))))
    errs = np.array(errs)
    assert np.all(np.diff(errs[:4, 0]) < 0) and np.all(np.diff(errs[:, 1]) < 0), errs
    # < 0.1 % with enough elements: 16 for bending (h^4), 128 for torsion (h^2)
    assert errs[1, 0] < 1e-3 and errs[-1, 1] < 1e-3, errs
    # torsion (linear elements) converges as h^2: halving h divides the error by ~4
    ratio = errs[-2, 1] / errs[-1, 1]
    assert 3.5 < ratio < 4.5, ratio


def test_mesh_stiffness_equals_eq3_and_te_force_equals_eq9():
    Km, Rg, Rp = 1.48e8, 38.1e-3, 30.0e-3  # unequal radii so a swapped R_g/R_p would show
    np.testing.assert_array_equal(elements.mesh_stiffness(Km, Rg, Rp), elements.paper_eq3(Km, Rg, Rp))
    np.testing.assert_array_equal(elements.mesh_te_force(Km, Rg, Rp), elements.paper_eq9(Km, Rg, Rp))
    # potential 1/2 Km (c.x - e)^2: gradient at x = 0 is -Km e c, i.e. the TE force is +Km e c
    c = elements.mesh_vector(Rg, Rp)
    x = np.array([1e-6, 0, 2e-5, -3e-6, 0, 1e-5])
    e = 4e-6
    Fm = Km * (c @ x - e)
    np.testing.assert_allclose(elements.mesh_stiffness(Km, Rg, Rp) @ x - elements.mesh_te_force(Km, Rg, Rp, e),
                               Fm * c, rtol=1e-12)
