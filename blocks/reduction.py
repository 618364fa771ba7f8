"""Reduced-order export: a balanced truncation of a diagram, with its RMS error.

`balanced_reduction` takes the diagram's state space (`blocks.assembly.assemble`: every block,
the sources' shaping filters driven by unit white noise), separates the marginal (rigid-body)
poles as `blocks.lyapunov.stable_part` does (they are dropped when the noise cannot reach them
or the outputs cannot see them), and truncates the stable part to ``n_states`` by square-root
balanced truncation, the controllability Gramian driven by the noise intensity. The error is
reported as the RMS of each output of the error system ``full - reduced`` under the same noise
(a Lyapunov equation on the two realizations side by side), beside the full and reduced RMS:
what a controller designer loses by using the small model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from blocks.assembly import assemble
from blocks.diagram import Diagram
from blocks.errors import PerformanceError
from blocks.lyapunov import noise_intensity, stable_covariance, stable_part
from blocks.spectra import Spectrum

__all__ = ["ReducedModel", "balanced_reduction"]


@dataclass(frozen=True)
class ReducedModel:
    """A balanced truncation and its accuracy under the diagram's noise.

    Attributes
    ----------
    system : control.StateSpace
        The reduced model, inputs and outputs named as in `Diagram.to_statespace`.
    n_full : states of the stable part of the full model
    rms_full, rms_reduced : (n_out,) RMS of each output, full and reduced, SI
    rms_error : (n_out,) RMS of each output of ``full - reduced``, SI
    hankel : Hankel singular values of the stable part (descending)
    """

    system: object
    n_full: int
    rms_full: np.ndarray
    rms_reduced: np.ndarray
    rms_error: np.ndarray
    hankel: np.ndarray


def balanced_reduction(
    diagram: Diagram,
    n_states: int,
    input_spectra: Mapping[str, Spectrum] | None = None,
    relative: bool = True,
) -> ReducedModel:
    """Balanced truncation of ``diagram`` to ``n_states`` states, with its RMS error.

    Parameters
    ----------
    diagram : Diagram
        A valid diagram with a realization for every block (sources: their shaping filters).
    n_states : int
        States kept (1 <= n_states < states of the stable part).
    input_spectra : mapping, optional
        Full-band white levels of exported inputs (as `blocks.lyapunov.lyapunov_rms`); others
        carry no power but stay inputs of the reduced model.
    relative : bool
        Balance each output divided by its full RMS (default), so that outputs of different
        sizes and units are kept equally well in relative terms; False: as they are (SI).

    Raises
    ------
    PerformanceError
        Bad ``n_states``, or a direct feedthrough of noise (infinite RMS).
    UnstableError
        Unstable poles, or marginal poles both reached by the noise and seen by the outputs.
    """
    import control as ct

    A, B, C, D = assemble(diagram)
    W = noise_intensity(diagram, dict(input_spectra or {}), B.shape[1])
    if np.any(np.abs(D @ W) > 0):
        raise PerformanceError(f"{diagram.name}: white noise reaches outputs directly (D != 0)")
    As, Bs, Cs = stable_part(A, B, C, drop=True, who=diagram.name)
    n = As.shape[0]
    if isinstance(n_states, bool) or not isinstance(n_states, int) or not 1 <= n_states < n:
        raise PerformanceError(f"n_states must be an integer in [1, {n - 1}], got {n_states!r}")
    full = np.sqrt(np.diag(stable_covariance(As, Bs, Cs, W)[0]))
    scale = 1.0 / np.where(full > 0, full, 1.0) if relative else np.ones(full.size)
    Tl, Tr, hsv = _balancing(As, Bs, scale[:, None] * Cs, W, n_states)
    Ar, Br, Cr = Tl @ As @ Tr, Tl @ Bs, Cs @ Tr
    system = ct.ss(
        Ar,
        Br,
        Cr,
        D,
        inputs=_input_names(diagram, B.shape[1]),
        outputs=list(diagram.output_names),
        name=f"{diagram.name}_reduced",
    )
    reduced = np.sqrt(np.clip(np.diag(stable_covariance(Ar, Br, Cr, W)[0]), 0, None))
    Ae = np.block([[As, np.zeros((n, n_states))], [np.zeros((n_states, n)), Ar]])
    err = stable_covariance(Ae, np.vstack([Bs, Br]), np.hstack([Cs, -Cr]), W)[0]
    return ReducedModel(system, n, full, reduced, np.sqrt(np.clip(np.diag(err), 0, None)), hsv)


def _balancing(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, W: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Square-root balanced truncation: ``(T_l, T_r, hankel)`` with ``T_l T_r = I_k``.

    Gramians ``A P + P A^T + B W B^T = 0`` and ``A^T Q + Q A + C^T C = 0`` (Schur and
    ``trsyl``), factored ``P = R R^T``, ``Q = L L^T`` by symmetric eigendecompositions (they
    may be singular); ``L^T R = U S V^T`` gives ``T_r = R V_k S_k^-1/2``,
    ``T_l = S_k^-1/2 U_k^T L^T``.
    """
    n = A.shape[0]
    P = stable_covariance(A, B, np.eye(n), W)[0]
    Q = stable_covariance(A.T, C.T, np.eye(n), np.eye(C.shape[0]))[0]
    R, L = _factor(P), _factor(Q)
    U, S, Vt = np.linalg.svd(L.T @ R)
    if S[k - 1] <= S[0] * 1e-14:
        raise PerformanceError(
            f"only {int(np.sum(S > S[0] * 1e-14))} states are controllable and observable; "
            f"ask for fewer than {k}"
        )
    scale = 1.0 / np.sqrt(S[:k])
    return (scale[:, None] * U[:, :k].T) @ L.T, R @ (Vt[:k].T * scale), S


def _factor(X: np.ndarray) -> np.ndarray:
    lam, V = np.linalg.eigh((X + X.T) / 2)
    return V * np.sqrt(np.clip(lam, 0, None))


def _input_names(diagram: Diagram, n_in: int) -> list[str]:
    names = list(diagram.input_names)
    for src in diagram.sources:
        names += src.noise_names
    if len(names) != n_in:
        raise PerformanceError(f"{diagram.name}: {len(names)} input names for {n_in} inputs")
    return names
