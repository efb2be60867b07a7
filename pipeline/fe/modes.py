"""Natural frequencies and the mode table of the FE track model (fe/modes.parquet)."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["natural_frequencies_hz", "mode_table"]

_GROUPS = ("rail", "railpad", "baseplate", "baseplate_pad", "sleeper")


def natural_frequencies_hz(model, n_modes: int) -> np.ndarray:
    """The first ``n_modes`` undamped natural frequencies of the model (Hz).

    Shift-invert Lanczos on (K, M) (:meth:`TrackFEModel.modal_basis`, cached).
    """
    if int(n_modes) != n_modes or n_modes < 1:
        raise ValueError(f"n_modes must be an integer >= 1, got {n_modes}")
    return model.modal_basis(n_modes=int(n_modes)).freqs_hz.copy()


def mode_table(model, basis=None) -> pd.DataFrame:
    """One row per mode: frequency, modal damping ratio and kinetic-energy shares.

    Columns: mode, frequency_hz, damping_ratio (φᵀCφ/(2ω), the diagonal of the modal
    damping), energy_share_<part> (φᵀ M_part φ, summing to 1 over the parts rail,
    railpad, baseplate, baseplate_pad, sleeper), dominant_part.
    """
    basis = model.modal_basis() if basis is None else basis
    phi = np.ascontiguousarray(basis.modes)
    w = basis.omega_rad_per_s
    cd = np.einsum("ij,ij->j", phi, model.C @ phi)
    df = pd.DataFrame({"mode": np.arange(1, len(w) + 1), "frequency_hz": basis.freqs_hz,
                       "damping_ratio": np.where(w > 0, cd / (2 * np.where(w > 0, w, 1)), 0.0)})
    mesh = model.mesh
    # φ_i (M φ)_i per DOF, summed over each part's DOFs: the lumped nodal share of the
    # part's kinetic energy (M φ formed once for all parts)
    e = phi * (model.M @ phi)
    share = []
    for g in _GROUPS:
        el = model.element_sets[g] if g != "rail" else np.concatenate(
            [model.element_sets["rail0"], model.element_sets["rail1"]])
        nodes = np.unique(mesh.elements[el])
        share.append(e[(3 * nodes[:, None] + np.arange(3)).ravel()].sum(axis=0))
    S = np.array(share)
    S = S / np.maximum(S.sum(axis=0), 1e-300)
    for g, s in zip(_GROUPS, S):
        df[f"energy_share_{g}"] = s
    df["dominant_part"] = np.array(_GROUPS)[np.argmax(S, axis=0)]
    return df
