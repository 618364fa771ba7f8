"""Block trades of the isolator corner and the optical-control bandwidth on the explorer's core:
one structural product per grid, then only the small isolator, attitude-loop and optical-control
pieces per point (the isoperformance grid and contour following of thesis 7.2.1 on the full
model).

The optical control (``oc``) and the sensor noise (``sn``) lie outside every feedback loop, at
the outputs, so every output's auto-PSD is (`tpf_sci.studies.explore`)::

    S_y(f) = g(f) (S_c(f) + S_n(f)),    g = |h_oc|^2

with ``S_c`` the PSD of the *core* (disturbance, isolator, plant, Cmatrix, attitude loop;
`tpf_sci.studies.explore_core`), which depends on the isolator corner only, and ``g`` and the
sensor noise ``S_n`` on the bandwidth only (its corner follows the bandwidth while it is tied,
``IntegratedOptions.sensor_noise_corner_hz is None``). The core's isolator output per unit
disturbance is ``W = h D + h^2 E X``, ``(I - h N) X = K P_t D``, ``N = K P_t E`` (a 3 x 3 solve per
frequency), and its derivative with respect to the isolator's scalar response ``h``::

    dW/dh = D + 2 h E X + h^2 E (I - h N)^-1 N X

gives ``dS_c/dcorner = 2 Re diag(P_c dW S W^H P_c^H) dh/dcorner``. On the trapezoid weights ``w``
of the fixed grid, ``var = w . (g (S_c + S_n))`` and::

    d var / d corner = w . (g dS_c),    d var / d bandwidth = w . (dg (S_c + S_n) + g dS_n)

A grid of corners x bandwidths then costs one core per corner, one filter and noise evaluation
per bandwidth, and a matrix product: no cut of the diagram and no solve per point. The values
and gradients are those of `TradeEvaluator` (the diagram cut by `blocks.sweep.BlockSweep`) to
rounding (tested on the reduced-size model, gradients also against finite differences).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from blocks.performance import trapezoid_weights
from blocks.spectra import FunctionSpectrum
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import OUTPUTS
from tpf_sci.model.variants import components_of
from tpf_sci.studies.explore_core import CoreParts, core_parts, wiring_problem

__all__ = ["CORE_FIELDS", "NOISE_STEP", "CoreTrades", "core_applies"]

#: The trade fields of `CoreTrades` and the block each needs in the variant.
CORE_FIELDS = {"isolator_corner_hz": "iso", "oc_bandwidth_hz": "oc"}


#: Relative step of the sensor noise's central difference in its corner (that of
#: `blocks.block.SourceBlock.spectrum_derivative`, which `TradeEvaluator` uses).
NOISE_STEP = 1e-6


def core_applies(model, variant: str, fields: Sequence[str]) -> bool:
    """Whether `CoreTrades` evaluates ``fields`` of ``variant``: the integrated model's blocks
    and wiring only (no added sources or filters: `explore_core.wiring_problem`), a Table 7.3
    variant, and fields among `CORE_FIELDS`."""
    if wiring_problem(model.full) is not None:
        return False
    try:
        components_of(variant)
    except ValueError:
        return False
    return all(f in CORE_FIELDS for f in fields)


class CoreTrades:
    """RMS and gradient of a variant versus the isolator corner and optical-control bandwidth,
    from the explorer's core (module notes). Same call as `TradeEvaluator`.

    Parameters
    ----------
    model : tpf_sci.model.simulation.TPFModel
        Built-in blocks only (`core_applies`).
    variant : str
        Table 7.3 model name; must contain the blocks of ``fields``.
    fields : sequence of str, from `CORE_FIELDS`
    grid : FrequencyGrid or array, optional (default the model's converged grid)

    Raises
    ------
    DesignError
        A field that is not in `CORE_FIELDS`, or whose block the variant lacks.
    """

    def __init__(self, model, variant: str, fields: Sequence[str], grid=None) -> None:
        self.model, self.variant, self.fields = model, variant, tuple(fields)
        enabled = components_of(variant)
        for f in self.fields:
            if f not in CORE_FIELDS:
                raise DesignError(f"{f!r} is not a core trade; choose from {tuple(CORE_FIELDS)}")
            if CORE_FIELDS[f] not in enabled:
                raise DesignError(f"field {f!r} needs block {CORE_FIELDS[f]!r} in the variant")
        self.grid = model.grid if grid is None else grid
        f_hz = np.asarray(getattr(self.grid, "f_hz", self.grid), float)
        self.f_hz, self.weights = f_hz, trapezoid_weights(f_hz)
        full = model.full
        self._iso = full.block("iso") if "iso" in enabled else None
        self._oc = full.block("oc") if "oc" in enabled else None
        self._sn = full.block("sn") if "sn" in enabled else None
        self._tied = model.options.integrated.sensor_noise_corner_hz is None
        if self._sn is not None:
            self._sn.spectrum(f_hz)  # checked once (positive semidefinite, finite)
        self.parts: CoreParts = core_parts(
            full, f_hz, full.block("rwa").spectrum(f_hz), "acs" in enabled
        )
        self.output_names = tuple(OUTPUTS)
        p = self.parts
        loop = (None, None) if p.K is None else (p.K @ p.Pt @ p.E, p.K @ p.Pt @ p.D)
        self._loop = (p.Pc @ p.D, p.Pc @ p.E, *loop)
        self.nominal = {
            "isolator_corner_hz": full.block("iso").parameters["corner_hz"],
            "oc_bandwidth_hz": full.block("oc").parameters["bandwidth_hz"],
        }

    # ------------------------------------------------------------------------ pieces
    def core(self, corner_hz: float, gradient: bool = True):
        """``(S_c, dS_c/dcorner)`` ``(nf, 15)`` each (the derivative None without the isolator
        or ``gradient``), per Hz and per Hz^2."""
        p = self.parts
        if self._iso is None:
            return p.output_psd(p.transfer(None)[0]), None
        iso = self._iso.with_parameters(corner_hz=float(corner_hz))
        h = iso.scalar_response(self.f_hz)
        hh = h[:, None, None]
        PcD, PcE, N, KPD = self._loop
        if N is None:  # no attitude loop: W = h D
            Y, dY = hh * PcD, PcD
        else:  # Pc W = h Pc D + h^2 Pc E X, (I - h N) X = K Pt D
            A_inv = np.linalg.inv(np.eye(3)[None] - hh * N)
            X = A_inv @ KPD
            Y = hh * (PcD + hh * (PcE @ X))
            if gradient:  # dX/dh = (I - h N)^-1 N X
                dY = PcD + PcE @ (2 * hh * X + hh**2 * (A_inv @ (N @ X)))
        YS = Y @ p.S
        psd = np.sum(YS * np.conj(Y), axis=2).real
        if not gradient:
            return psd, None
        dh = iso.response_derivative(self.f_hz, "corner_hz")[:, 0, 0]
        d_psd = 2 * (np.sum(np.conj(YS) * dY, axis=2) * dh[:, None]).real
        return psd, d_psd

    def outer(self, bandwidth_hz: float, gradient: bool = True):
        """``(g, dg, S_n, dS_n)``: the optical control's ``|h|^2`` ``(nf,)`` and the sensor
        noise's auto-PSDs ``(nf, 15)`` at a bandwidth, with their derivatives per Hz (None
        without ``gradient``; zero where the block is absent or its corner not tied)."""
        nf, ny = self.f_hz.size, len(self.output_names)
        g, dg = np.ones(nf), np.zeros(nf)
        if self._oc is not None:
            oc = self._oc.with_parameters(bandwidth_hz=float(bandwidth_hz))
            h = oc.scalar_response(self.f_hz)
            g = np.abs(h) ** 2
            if gradient:
                dh = oc.response_derivative(self.f_hz, "bandwidth_hz")[:, 0, 0]
                dg = 2 * (np.conj(h) * dh).real
        Sn, dSn = np.zeros((nf, ny)), np.zeros((nf, ny))
        if self._sn is not None:
            corner = float(bandwidth_hz) if self._tied else self._sn.parameters["corner_hz"]
            Sn = self._noise(corner)
            if gradient and self._tied:
                step = NOISE_STEP * abs(corner)
                dSn = (self._noise(corner + step) - self._noise(corner - step)) / (2 * step)
        if not gradient:
            return g, None, Sn, None
        return g, dg, Sn, dSn

    def _noise(self, corner_hz: float) -> np.ndarray:
        """The sensor noise's auto-PSDs ``(nf, 15)`` at a corner: its spectrum function without
        the positive-semidefinite check of every matrix (the noise is diagonal and >= 0; the
        nominal spectrum is checked once at construction)."""
        spectrum = self._sn.with_parameters(corner_hz=corner_hz).spectrum
        S = (
            spectrum.func(self.f_hz)
            if isinstance(spectrum, FunctionSpectrum)
            else spectrum(self.f_hz)
        )
        return np.einsum("fii->fi", S).real

    # ------------------------------------------------------------------------ evaluation
    def __call__(self, values: Sequence[float], gradient: bool = True):
        """``(rms (15,), d_rms (15, n_fields) or None)`` at field values (Hz)."""
        vals = dict(self.nominal)
        vals.update({f: float(v) for f, v in zip(self.fields, values, strict=True)})
        rms, d = self.grid_values([vals["isolator_corner_hz"]], [vals["oc_bandwidth_hz"]], gradient)
        if not gradient:
            return rms[0, 0], None
        cols = [d[0, 0, :, list(CORE_FIELDS).index(f)] for f in self.fields]
        return rms[0, 0], np.column_stack(cols) if cols else np.zeros((rms.shape[2], 0))

    def grid_values(
        self, corners: Sequence[float], bandwidths: Sequence[float], gradient: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """RMS ``(n_corners, n_bandwidths, 15)`` and d RMS / d (corner, bandwidth)
        ``(..., 2)`` per Hz (None without ``gradient``) over the grid of both fields."""
        w = self.weights
        outs = [self.outer(b, gradient) for b in bandwidths]
        Gw = np.array([w * o[0] for o in outs])
        noise = np.array([Gw[j] @ o[2] for j, o in enumerate(outs)])
        ny = len(self.output_names)
        var = np.zeros((len(corners), len(bandwidths), ny))
        dvar = np.zeros((*var.shape, 2))
        for i, c in enumerate(corners):
            Sc, dSc = self.core(c, gradient)
            var[i] = Gw @ Sc + noise
            if gradient:
                if dSc is not None:
                    dvar[i, :, :, 0] = Gw @ dSc
                for j, (_, dg, Sn, dSn) in enumerate(outs):
                    dvar[i, j, :, 1] = (w * dg) @ (Sc + Sn) + Gw[j] @ dSn
        rms = np.sqrt(var)
        if not gradient:
            return rms, None
        with np.errstate(divide="ignore", invalid="ignore"):
            d_rms = np.where(rms[..., None] > 0, dvar / (2 * rms[..., None]), 0.0)
        return rms, d_rms
