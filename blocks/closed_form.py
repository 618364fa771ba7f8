"""Closed-form RMS of an open-loop modal chain: no frequency grid.

A diagram qualifies when its only dynamics are one modal block (the modal protocol of
`blocks.performance`, with second-order modes ``g_k = 1 / (w_k^2 - w^2 + 2 j zeta_k w_k w)``,
rigid-body modes allowed), every other block is a static `GainBlock` (no feedback through the
modal block, no path around it), and every stochastic input's density is an exact sum of
power-law bands (`blocks.spectra.PowerBand`: white noise, or the reaction-wheel ``K f^4`` per
harmonic band). The response from group ``g`` to the outputs is then ``Q C diag(g) B U_g`` with
constant ``Q`` and ``U_g``, and each output's variance over a band is a sum over mode pairs of
closed-form partial-fraction integrals (`blocks.modal_integrals`), exact to rounding: the grid
error of the trapezoid engine (`blocks.performance.analyze`) is absent, and the cost does not
grow with how sharp the modes are. Discrete lines (`blocks.spectra.LineSpectrum`) are added
exactly, as the engine does.

The chain is verified, not assumed: the block's modal terms are compared with the pole-residue
form of its natural frequencies and damping, and the engine's composed response with
``Q C diag(g) B U`` (and ``Q``, ``U`` between frequencies) at a few frequencies in the band.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks.block import Block, GainBlock
from blocks.diagram import Diagram
from blocks.errors import PerformanceError
from blocks.frequency import Column, compile_diagram, compose, is_modal, modal_terms, output_signals
from blocks.lines import line_variance
from blocks.modal_integrals import ModalPoles
from blocks.performance import StochasticGroup, stochastic_groups
from blocks.spectra import Spectrum, clipped_bands

__all__ = ["ClosedFormResult", "closed_form_analysis"]

#: Relative tolerance of the chain checks (modal terms, constant gains, no bypass).
CHECK_RTOL = 1e-8
#: Fractions of the band where the chain is checked.
_CHECK_AT = np.array([0.1234, 0.4321, 0.8765])


@dataclass(frozen=True)
class ClosedFormResult:
    """Exact output variances of an open-loop modal chain over a band.

    Attributes
    ----------
    output_names : output labels
    band_hz : ``(f_lo, f_hi)`` the densities are integrated over, Hz
    variance, rms : (ny,) variance (output units^2) and its square root: densities over the
        band plus every discrete line
    line_variance : (ny,) the discrete lines' part of ``variance``
    stochastic_inputs : names of the signals carrying power
    mode_frequencies_hz : (n_modes,) of the modal block
    mode_variance : (ny, n_modes) or None
        Per-mode contributions of the densities (DOCS definition, ``Re int (H_k S H^H)_ii``);
        they sum over modes to ``variance - line_variance``. Computed on request.
    """

    output_names: tuple[str, ...]
    band_hz: tuple[float, float]
    variance: np.ndarray
    rms: np.ndarray
    line_variance: np.ndarray
    stochastic_inputs: tuple[str, ...]
    mode_frequencies_hz: np.ndarray
    mode_variance: np.ndarray | None = None


def closed_form_analysis(
    diagram: Diagram,
    band: tuple[float, float],
    input_spectra: Mapping[str, Spectrum] | None = None,
    outputs: Sequence[str] | None = None,
    modes: bool = False,
) -> ClosedFormResult:
    """Exact RMS of the outputs of an open-loop modal chain, its densities integrated over
    ``band`` (the module docstring says which diagrams qualify).

    Parameters
    ----------
    diagram : Diagram
    band : (f_lo, f_hi), Hz, ``0 <= f_lo < f_hi < inf``; the analogue of a grid's ends (a
        rigid-body mode under white noise needs ``f_lo > 0``)
    input_spectra, outputs : as in `blocks.performance.analyze`
    modes : also compute the per-mode contributions (O(n_modes^2) per spectrum band)

    Raises
    ------
    PerformanceError
        No stochastic input, a bad band, a spectrum without power-law bands (naming it), a
        diagram that is not an open-loop modal chain (naming the block or the failed check).
    """
    f_lo, f_hi = (float(b) for b in band)
    if not 0 <= f_lo < f_hi < np.inf:
        raise PerformanceError(f"band must satisfy 0 <= f_lo < f_hi < inf, got {band}")
    groups, _ = stochastic_groups(diagram, input_spectra)
    if not groups:
        raise PerformanceError(f"{diagram.name}: no stochastic input; RMS needs one")
    plant = _modal_block(diagram)
    poles = _poles(plant)
    outs, names = output_signals(diagram, outputs)
    fc = f_lo + (f_hi - f_lo) * _CHECK_AT
    g, C_modes, B_modes = modal_terms(plant, fc)
    reference = poles.transfer(fc)
    if np.any(np.abs(g - reference) > CHECK_RTOL * np.abs(reference)):
        raise PerformanceError(
            f"block {plant.name!r}: modal terms are not the second-order modes of its "
            "natural_frequencies_hz and damping_ratios; the closed form does not apply"
        )
    Q = _constant(_output_map(diagram, plant, fc, outs), f"{plant.name} outputs to outputs")
    C = Q @ C_modes
    plan = compile_diagram(diagram)
    var = np.zeros(len(outs))
    mode_var = np.zeros((len(outs), poles.n_modes)) if modes else None
    for grp in groups:
        bands = _bands(grp, f_lo, f_hi)
        T, U = compose(plan, fc, list(grp.columns), outs, record_inputs=[plant.name])
        U = U.get(plant.name, np.zeros((fc.size, plant.n_inputs, len(grp.columns))))
        B = B_modes @ _constant(U, f"{grp.name} to {plant.name} inputs")
        _check_close(
            T,
            np.einsum("ik,fk,kc->fic", C, g, B),
            f"{diagram.name}: {grp.name} reaches the outputs other than through {plant.name!r}",
        )
        var += poles.variance(C, B, bands)
        if mode_var is not None:
            mode_var += poles.mode_variance(C, B, bands)
    lines = line_variance(plan, groups, outs)
    variance = var + lines
    return ClosedFormResult(
        tuple(names),
        (f_lo, f_hi),
        variance,
        np.sqrt(np.maximum(variance, 0.0)),
        lines,
        tuple(c.name for grp in groups for c in grp.columns),
        np.asarray(plant.natural_frequencies_hz, float),
        mode_var,
    )


def _modal_block(diagram: Diagram) -> Block:
    """The one modal block; every other block must be a source or a static gain."""
    modal = [b for b in diagram.blocks if is_modal(b)]
    if len(modal) != 1:
        raise PerformanceError(
            f"{diagram.name}: the closed form needs exactly one modal block, found "
            f"{[b.name for b in modal]}"
        )
    for b in diagram.blocks:
        static = isinstance(b, GainBlock) and type(b)._response is GainBlock._response
        if b is not modal[0] and not getattr(b, "is_source", False) and not static:
            raise PerformanceError(
                f"{diagram.name}: block {b.name!r} ({type(b).__name__}) is dynamic; the closed "
                "form takes a modal block and static gains only"
            )
    return modal[0]


#: The poles of recent modal blocks (a block's variants and inputs share them).
_POLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _poles(plant: Block) -> ModalPoles:
    """`ModalPoles` of the block's modes, reused while the block lives and its modes agree."""
    omega = 2 * np.pi * np.asarray(plant.natural_frequencies_hz, float)
    zeta = np.asarray(plant.damping_ratios, float)
    known = _POLES.get(plant)
    if known is None or not (
        np.array_equal(known.omega, omega) and np.array_equal(known.zeta, zeta)
    ):
        known = _POLES[plant] = ModalPoles.of(omega, zeta)
    return known


def _output_map(diagram: Diagram, plant: Block, f: np.ndarray, outs) -> np.ndarray:
    """Response ``(nf, ny, n_plant_out)`` of the outputs to the modal block's outputs."""
    cut = [Column("output", plant.name, i, n) for i, n in enumerate(plant.output_names)]
    plan = compile_diagram(diagram, cut=[plant.name])
    return compose(plan, f, cut, outs, cut=[plant.name])[0]


def _constant(M: np.ndarray, what: str) -> np.ndarray:
    """``M[0]`` (real) after checking ``M (nf, a, b)`` is real and the same at every frequency."""
    scale = max(float(np.max(np.abs(M), initial=0.0)), 1e-300)
    if np.max(np.abs(M - M[0]), initial=0.0) > CHECK_RTOL * scale or (
        np.max(np.abs(M.imag), initial=0.0) > CHECK_RTOL * scale
    ):
        raise PerformanceError(
            f"the map from {what} is not a constant real gain (feedback or dynamics around "
            "the modal block): the closed form does not apply"
        )
    return M[0].real


def _check_close(value: np.ndarray, expected: np.ndarray, message: str) -> None:
    scale = max(float(np.max(np.abs(expected), initial=0.0)), 1e-300)
    if np.max(np.abs(value - expected), initial=0.0) > CHECK_RTOL * scale:
        raise PerformanceError(message)


def _bands(group: StochasticGroup, f_lo: float, f_hi: float) -> list[tuple]:
    """The group's power-law bands clipped to ``[f_lo, f_hi]``, as ``(lo, hi, p, S0)``."""
    bands = group.spectrum.power_bands
    if bands is None:
        raise PerformanceError(
            f"spectrum of {group.name} ({type(group.spectrum).__name__}) has no power-law band "
            "description (power_bands); the closed form needs white or f^p bands"
        )
    return [(b.lo_hz, b.hi_hz, b.power, b.level) for b in clipped_bands(bands, f_lo, f_hi)]
