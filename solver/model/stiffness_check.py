"""The check of a caller's 6x6 PDL stiffness (the paper's substructure element): NumPy only,
so that the case's validator can import it at the top without pulling in the PDL model."""

from __future__ import annotations

import numpy as np

SYMMETRY_RTOL = 1e-6
"""Largest |K - K^T| accepted, as a fraction of the largest |entry|."""


def check_user_stiffness(K: object) -> np.ndarray:
    """Validate a caller's 6x6 stiffness (the paper's substructure element) and return it.

    Requires shape (6, 6), finite real entries, symmetry to ``1e-6`` of the largest
    ``|entry|``, and positive definiteness (Cholesky). Raises ``ValueError`` naming the fault;
    otherwise returns a float copy with the entries unchanged.
    """
    try:
        raw = np.array(K)
        if np.iscomplexobj(raw):
            raise ValueError("stiffness matrix must be real, got complex entries")
        k = raw.astype(float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"stiffness matrix must be a 6x6 array of real numbers: {exc}") from None
    if k.shape != (6, 6):
        raise ValueError(
            f"stiffness matrix must be 6x6 (ux, uy, uz, rx, ry, rz), got shape {k.shape}"
        )
    bad = np.argwhere(~np.isfinite(k))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"stiffness matrix entry K[{i}][{j}] is not finite ({k[i, j]})")
    scale = float(np.abs(k).max())
    asym = np.abs(k - k.T)
    i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
    if asym[i, j] > SYMMETRY_RTOL * scale:
        raise ValueError(
            f"stiffness matrix is not symmetric: K[{i}][{j}] = {k[i, j]:.6g} but "
            f"K[{j}][{i}] = {k[j, i]:.6g} (tolerance {SYMMETRY_RTOL:g} x max |entry| "
            f"= {SYMMETRY_RTOL * scale:.3g})"
        )
    try:
        np.linalg.cholesky(k)
    except np.linalg.LinAlgError:
        smallest = float(np.linalg.eigvalsh(0.5 * (k + k.T)).min())
        raise ValueError(
            f"stiffness matrix is not positive definite: smallest eigenvalue {smallest:.6g}"
        ) from None
    return k
