"""Symmetric and antisymmetric perturbations at the 3D symmetry plane, against the full span.

The half wing's grid mirrored in y = 0 is a full-span grid with no symmetry plane. About a
mirror-symmetric state, the full-span Jacobian maps a symmetric (antisymmetric) extension
of a half-domain perturbation to the symmetric (antisymmetric) extension of the half
model's Jacobian applied to it -- exactly, if the half model's ghosts are right: in the
basis of symmetric and antisymmetric extensions the full-span Jacobian is block diagonal,
its blocks the two half models' Jacobians (so its spectrum is the union of theirs).
"""

import numpy as np
import pytest

from casflutter.aero.euler.fv import prim_to_cons
from casflutter.aero.euler.fv3d import EulerFV3D
from casflutter.aero.euler.linear import fluid_operators
from casflutter.aero.euler.wing_grid import (BoundaryPatch, StructuredGrid, WingPlanform,
                                             make_wing_grid)

MACH, ALPHA = 0.7, 1.5
# conserved-state reflection in y = 0 (rho v changes sign)
REFLECT = np.array([1.0, 1.0, -1.0, 1.0, 1.0])


def _full_span(half):
    """The half wing's grid and its mirror image as one block with both tips and no
    symmetry plane; returns the grid and the full cell id of every half cell's image and
    of the half cell itself (n_half,), (n_half,)."""
    nic, njc, nkc = half.cell_shape
    X = half.nodes
    image = X[:, :, :0:-1].copy()
    image[..., 1] *= -1.0
    nodes = np.concatenate([image, X], axis=2)
    shape = (nic, njc, 2 * nkc)
    # half cell k <-> full cells nkc - 1 - k (image) and nkc + k (itself)
    kind_of_k = {}
    for p in half.patches:
        if p.axis == 1 and p.side == 0:
            idx = np.unravel_index(p.cells[:, 0], half.cell_shape, order="F")
            for k in np.unique(idx[2]):
                kind_of_k[int(k)] = p.kind

    def cid(i, j, k):
        return np.ravel_multi_index((i, j, k), shape, order="F")

    def fid(axis, i, j, k):
        fshape = list(shape)
        fshape[axis] += 1
        return np.ravel_multi_index((i, j, k), tuple(fshape), order="F")

    def grid(*ranges):
        return [a.ravel(order="F") for a in np.meshgrid(*ranges, indexing="ij")]

    ai, aj, ak = np.arange(nic), np.arange(njc), np.arange(2 * nkc)
    m = np.arange(2)
    patches = []
    J, K = grid(aj, ak)
    for side, i_face, inner, across in ((0, 0, m, nic - 1 - m), (1, nic, nic - 1 - m, m)):
        patches.append(BoundaryPatch(f"cut-{side}", "periodic-cut", 0, side,
                                     fid(0, np.full_like(J, i_face), J, K),
                                     cid(inner[None], J[:, None], K[:, None]),
                                     cid(across[None], J[:, None], K[:, None]), "identity"))
    half_k = np.where(ak < nkc, nkc - 1 - ak, ak - nkc)
    for kind in ("wall", "tip-cap"):
        ks = ak[np.array([kind_of_k[int(k)] == kind for k in half_k])]
        I, K = grid(ai, ks)
        cells = cid(I[:, None], m[None], K[:, None])
        ghosts = cells if kind == "wall" else cid(nic - 1 - I[:, None], m[None], K[:, None])
        patches.append(BoundaryPatch(kind, kind, 1, 0, fid(1, I, np.zeros_like(I), K), cells,
                                     ghosts, "mirror" if kind == "wall" else "identity"))
    I, K = grid(ai, ak)
    patches.append(BoundaryPatch("ff-outer", "farfield", 1, 1, fid(1, I, np.full_like(I, njc), K),
                                 cid(I[:, None], njc - 1 - m[None], K[:, None]),
                                 np.full((I.size, 2), -1), "none"))
    I, J = grid(ai, aj)
    for side, k_face, inner in ((0, 0, m), (1, 2 * nkc, 2 * nkc - 1 - m)):
        patches.append(BoundaryPatch(f"ff-tip-{side}", "farfield", 2, side,
                                     fid(2, I, J, np.full_like(I, k_face)),
                                     cid(I[:, None], J[:, None], inner[None]),
                                     np.full((I.size, 2), -1), "none"))
    full = StructuredGrid(nodes, tuple(patches), name="full-span")
    i, j, k = np.unravel_index(np.arange(half.n_cells), half.cell_shape, order="F")
    return full, cid(i, j, nkc - 1 - k), cid(i, j, nkc + k)


@pytest.fixture(scope="module")
def models():
    plan = WingPlanform(semi_span=1.5, taper=0.7, sweep_le_deg=15.0, twist_tip_deg=-1.5)
    half = make_wing_grid(plan, "naca0012", level="tiny")
    full, image, itself = _full_span(half)
    return EulerFV3D(half), EulerFV3D(full), image, itself


def _symmetric_state(fv_half, image, itself, n_full, seed=3):
    rng = np.random.default_rng(seed)
    P = np.tile(fv_half.freestream_primitives(MACH, ALPHA), (fv_half.n_cells, 1))
    P *= 1.0 + 0.05 * rng.standard_normal(P.shape)
    P[:, 2] += 0.05 * rng.standard_normal(fv_half.n_cells)   # cross flow, odd in y
    w = prim_to_cons(P)
    w_full = np.empty((n_full, 5))
    w_full[itself], w_full[image] = w, w * REFLECT
    return w, w_full


def _extend(dw, image, itself, n_full, parity):
    out = np.empty((n_full, 5))
    out[itself], out[image] = dw, parity * dw * REFLECT
    return out.ravel()


def test_full_span_grid_is_a_closed_block(models):
    fv_half, fv_full, image, itself = models
    assert fv_full.n_cells == 2 * fv_half.n_cells
    # the full grid has no symmetry plane; the half grid's is found
    assert fv_full.symmetry_faces == {}
    assert fv_half.symmetry_faces["wall"].sum() == np.prod(fv_half.cell_shape[:2])


@pytest.mark.parametrize("order", [2, 1])
def test_half_model_jacobians_are_the_full_span_jacobian_restricted(models, order):
    fv_half, fv_full, image, itself = models
    w, w_full = _symmetric_state(fv_half, image, itself, fv_full.n_cells)
    Jf, Rf = fv_full.jacobian(w_full, MACH, ALPHA, order=order, return_residual=True)
    Js, Rs = fv_half.jacobian(w, MACH, ALPHA, order=order, return_residual=True)
    Ja = fv_half.jacobian(w, MACH, ALPHA, order=order, antisymmetric=True)
    np.testing.assert_allclose(Rs, Rf[itself], atol=1e-13)
    rng = np.random.default_rng(order)
    for parity, J in ((1.0, Js), (-1.0, Ja)):
        dw = rng.standard_normal((fv_half.n_cells, 5))
        full = Jf @ _extend(dw, image, itself, fv_full.n_cells, parity)
        half = J @ dw.ravel()
        # the whole full-span image is the extension of the half model's (no leak into
        # the other parity)
        expect = _extend(half.reshape(-1, 5), image, itself, fv_full.n_cells, parity)
        assert np.abs(full - expect).max() < 1e-12 * np.abs(half).max()
    # and the two half Jacobians differ (the test would not see a dropped flag otherwise)
    assert abs(Js - Ja).max() > 1e-3 * abs(Js).max()


def test_antisymmetric_flag_needs_a_symmetry_plane(models):
    _, fv_full, _, _ = models
    w = fv_full.uniform_state(MACH, ALPHA)
    with pytest.raises(ValueError, match="symmetry plane"):
        fv_full.jacobian(w, MACH, ALPHA, antisymmetric=True)
