"""Structural-parameter trades: FE eigen-sensitivities, d(RMS)/d(parameter), reduced-basis
re-analysis and full re-analysis of the integrated TPF model (thesis 8.2).

A structural parameter is any numeric `DesignVector` / `ConstantsVector` field that keeps the FE
topology (``truss_modulus``, ``truss_density``, ``element_radius``, ``mirror_modulus``...). It is
handled as a *scale factor* ``s`` on the nominal value (vector fields scaled uniformly), so every
derivative here is per unit relative change, ``d/ds = p d/dp`` at ``s = 1``.

``dK/ds, dM/ds`` come from the assembled, constraint-reduced matrices at ``s = 1 -/+ h, h/2``
(`models.structure.sensitivity.matrix_derivatives`, Richardson-extrapolated): exact for the
moduli and densities, which enter linearly, and for the element radius (r^2 and r^4); so
``dK/ds`` of the truss modulus is exactly the truss part of K (the mirror and mount moduli carry
the chapter-7 stiffening factor, which scales with them). A structural change
reaches three blocks of the diagram: the modal plant (frequencies and shapes), the ACS (its
bandwidth is ``acs_bandwidth_factor`` times the first flexible mode) and the ACS gains through the
spacecraft inertia. The "full re-analysis" `reanalyze` rebuilds exactly those from a new FE
solution (the Cmatrix depends on the optics only) and analyses on a fixed grid, so that its
finite differences check `fe_rms_gradient`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from blocks import FrequencyGrid
from blocks.performance import PerformanceResult, analyze
from blocks.sensitivity import GradientResult
from models.structure import Modes, assemble, mass_properties, reduce
from models.structure.modal import modal_transfer, modal_transfer_derivative
from models.structure.reduced import DROP_TOL, ReducedBasis, check_drop_tol
from models.structure.sensitivity import (
    ModalSensitivity,
    central_difference,
    matrix_derivatives,
    modal_sensitivities,
)
from tpf_sci.cache import load_or_build
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.structure.fe_cache import fe_solution, solve_spacecraft
from tpf_sci.structure.spacecraft import StructureOptions, build_spacecraft
from tpf_sci.studies import basis_cache

__all__ = [
    "BASIS_MARGIN",
    "FESensitivities",
    "PlantBasis",
    "ReanalysisBasis",
    "StructuralMatrices",
    "fe_rms_gradient",
    "fe_sensitivities",
    "plant_basis",
    "plant_modes",
    "reanalysis_basis",
    "reanalyze",
    "reduced_basis",
    "reduced_modes",
    "required_margin",
    "scaled",
    "structural_matrices",
    "structural_solution",
    "with_solution",
]


def scaled(
    design: DesignVector, constants: ConstantsVector, field: str, scale: float
) -> tuple[DesignVector, ConstantsVector]:
    """Design and constants with one numeric field multiplied by ``scale`` (vectors uniformly).

    Raises
    ------
    DesignError
        Unknown or non-numeric field (named).
    """
    for vec, kind in ((design, "design"), (constants, "constants")):
        if field in {f.name for f in dataclasses.fields(vec)}:
            value = getattr(vec, field)
            if isinstance(value, tuple):
                new = tuple(scale * v for v in value)
            elif isinstance(value, float):
                new = scale * value
            else:
                raise DesignError(f"{kind} field {field!r} is not a real number or vector")
            changed = dataclasses.replace(vec, **{field: new})
            return (changed, constants) if kind == "design" else (design, changed)
    raise DesignError(f"unknown design or constants field {field!r}")


@dataclass(frozen=True)
class StructuralMatrices:
    """Constraint-reduced stiffness and mass with the reduction (``u_full = T u_reduced``)."""

    K: sp.csc_matrix
    M: sp.csc_matrix
    T: sp.csr_matrix
    retained: np.ndarray


def structural_matrices(
    design: DesignVector, constants: ConstantsVector, options: StructureOptions | None = None
) -> StructuralMatrices:
    """Assembled and reduced K, M of the spacecraft (consistent mass, as `fe_cache`)."""
    sc = build_spacecraft(design, constants, options)
    Kr, Mr, T, retained = reduce(sc.model, *assemble(sc.model))
    return StructuralMatrices(Kr, Mr, sp.csr_matrix(T), retained)


def _inertia(design, constants, options) -> np.ndarray:
    sc = build_spacecraft(design, constants, options)
    return np.diag(mass_properties(sc.model).inertia).copy()


SENS_STEP = 0.1
"""Default relative step of the matrix and inertia derivatives (`central_difference`)."""


@dataclass(frozen=True)
class FESensitivities:
    """Modal sensitivities of a TPF model to structural scale factors.

    Attributes
    ----------
    fields : parameter names (each a scale factor s, nominal 1)
    matrices : nominal reduced K, M and the reduction
    dK, dM : per field, d/ds of the reduced matrices
    modal : per field, `ModalSensitivity` in the reduced space
    shapes : (n_reduced, n_modes) nominal shapes in the reduced space
    d_inertia : (n_fields, 3) d(principal inertia about x, y, z)/ds, kg m^2
    """

    fields: tuple[str, ...]
    matrices: StructuralMatrices
    dK: tuple[sp.csc_matrix, ...]  # noqa: N815 (the matrices' names)
    dM: tuple[sp.csc_matrix, ...]  # noqa: N815
    modal: tuple[ModalSensitivity, ...]
    shapes: np.ndarray
    d_inertia: np.ndarray

    def d_frequencies_hz(self, field: str) -> np.ndarray:
        """d f_k / ds of every mode, Hz."""
        return self.modal[self.fields.index(field)].d_frequencies_hz


def fe_sensitivities(
    model, fields: Sequence[str], rel_step: float = SENS_STEP, cache: bool = True, cache_dir=None
) -> FESensitivities:
    """Eigen-sensitivities of the model's FE solution to scale factors on ``fields``.

    ``model`` is a `tpf_sci.model.simulation.TPFModel`; ``rel_step`` is the `central_difference`
    step of the matrix and inertia derivatives (exact for the moduli, densities and radii). With
    ``cache`` (default) the result is read from or stored in the cache directory ``cache_dir``
    (`tpf_sci.studies.basis_cache`, keyed by the FE solution, its modes, the fields and the step).
    """
    for field in fields:  # named errors before any work
        scaled(model.design, model.constants, field, 1.0)
    if not cache:
        return _fe_sensitivities(model, fields, rel_step)
    key = basis_cache.sensitivities_key(model.solution, fields, rel_step)
    return load_or_build(
        "sens",
        key,
        cache_dir,
        basis_cache.load_sensitivities,
        lambda: _fe_sensitivities(model, fields, rel_step),
        basis_cache.save_sensitivities,
    )


def _fe_sensitivities(model, fields: Sequence[str], rel_step: float) -> FESensitivities:
    d, c, opt = model.design, model.constants, model.options.structure
    nominal = structural_matrices(d, c, opt)
    modes = model.solution.modes
    shapes = modes.shapes[nominal.retained]
    dK, dM, dI = [], [], []
    for field in fields:

        def build(s, field=field):
            mats = structural_matrices(*scaled(d, c, field, s), opt)
            return mats.K, mats.M

        a, b = matrix_derivatives(build, 1.0, rel_step)
        dK.append(a)
        dM.append(b)
        dI.append(
            central_difference(
                lambda s, field=field: _inertia(*scaled(d, c, field, s), opt), 1.0, rel_step
            )
        )
    lam = np.sign(modes.omega) * modes.omega**2
    modal = modal_sensitivities(nominal.K, nominal.M, dK, dM, lam, shapes, modes.n_rigid)
    return FESensitivities(
        tuple(fields), nominal, tuple(dK), tuple(dM), tuple(modal), shapes, np.array(dI)
    )


def _plant_nodes(model) -> tuple[dict[str, int], dict[str, int]]:
    return model.plant.input_nodes, model.plant.output_nodes


def structural_solution(
    design: DesignVector,
    constants: ConstantsVector,
    options: StructureOptions | None = None,
    solver: str | None = None,
    cache_dir=None,
):
    """FE solution: the cached `fe_solution` (``solver=None``) or an uncached solve with
    ``solve_modes(solver=...)`` (``"dense"``: LAPACK, exact to rounding, small models only)."""
    if solver is None:
        return fe_solution(design, constants, options, cache_dir)
    return solve_spacecraft(design, constants, options, solver=solver)


def with_solution(model, solution):
    """The TPF model with another FE solution of the same design (plant and ACS rebuilt)."""
    return model.with_structure(solution.modes, np.diag(solution.inertia), solution)


def reanalyze(
    model,
    variant: str,
    field: str,
    scale: float,
    grid: FrequencyGrid | np.ndarray | None = None,
    solver: str | None = None,
    cache_dir=None,
) -> PerformanceResult:
    """Full re-analysis with one field scaled: new FE solve, plant and ACS rebuilt, analysed
    on ``grid`` (default the model's grid); ``solver`` as in `structural_solution`."""
    d, c = scaled(model.design, model.constants, field, scale)
    sol = structural_solution(d, c, model.options.structure, solver, cache_dir)
    diagram = model.with_structure(sol.modes, np.diag(sol.inertia)).variant(variant)
    return analyze(
        diagram, model.grid if grid is None else grid, modal=False, check_stability=False
    )


def _rows(model, modes: Modes) -> tuple[list[int], list[int]]:
    inputs, outputs = _plant_nodes(model)
    rows_in = [modes.row(n, k) for n in inputs.values() for k in range(6)]
    rows_out = [modes.row(n, k) for n in outputs.values() for k in range(6)]
    return rows_in, rows_out


def fe_rms_gradient(
    model, variant: str, sens: FESensitivities, grid: FrequencyGrid | np.ndarray | None = None
) -> GradientResult:
    """Analytic d(RMS)/ds of every output for each field of ``sens`` (per unit relative change).

    Chain rule through the plant (``dg_k = -g_k^2 (d lambda_k + 2 j zeta w d omega_k)`` and the
    shape derivatives at the plant's nodes) and the ACS (bandwidth through ``d f_1`` and gains
    through the inertia; the ACS response is linear in the inertia).
    """
    from blocks.sensitivity import directional_rms_gradient

    diagram = model.variant(variant)
    grid = model.grid if grid is None else grid
    plant = diagram.block("plant")
    modes = model.solution.modes
    rows_in, rows_out = _rows(model, modes)
    T = sens.matrices.T
    zeta = plant.zeta
    directions = []
    for k, ms in enumerate(sens.modal):
        dphi_in = T[rows_in] @ ms.d_shapes
        dphi_out = T[rows_out] @ ms.d_shapes
        direction = {"plant": _plant_derivative(plant, ms, dphi_in, dphi_out, zeta)}
        if "acs" in diagram.block_names:
            d_f1 = ms.d_frequencies_hz[modes.n_rigid]
            direction["acs"] = _acs_derivative(diagram.block("acs"), model, d_f1, sens.d_inertia[k])
        directions.append(direction)
    names, rms, dvar, drms = directional_rms_gradient(diagram, grid, directions)
    return GradientResult(names, sens.fields, rms, dvar, drms)


def _plant_derivative(plant, ms: ModalSensitivity, dphi_in, dphi_out, zeta):
    omega, phi_in, phi_out = plant.omega, plant.phi_in, plant.phi_out

    def d_response(f: np.ndarray) -> np.ndarray:
        g = modal_transfer(omega, zeta, f)
        dg = modal_transfer_derivative(g, omega, zeta, f, ms.d_eigenvalues, ms.d_omega)
        return (
            np.einsum("ok,fk,ik->foi", dphi_out, g, phi_in, optimize=True)
            + np.einsum("ok,fk,ik->foi", phi_out, g, dphi_in, optimize=True)
            + np.einsum("ok,fk,ik->foi", phi_out, dg, phi_in, optimize=True)
        )

    return d_response


def _acs_derivative(acs, model, d_f1: float, d_inertia: np.ndarray):
    d_bw = model.design.acs_bandwidth_factor * d_f1

    def d_response(f: np.ndarray) -> np.ndarray:
        per_axis = np.einsum("fii->fi", acs.response(f)) * (d_inertia / acs.inertia)[None]
        return d_bw * acs.response_derivative(f, "bandwidth_hz") + per_axis[:, :, None] * np.eye(3)

    return d_response


BASIS_MARGIN = 0.15
"""Default `reanalysis_basis` margin: nominal modes to 1.15 f_max, enough for stiffness scale
factors down to 1 / 1.15**2 = 0.756 (see `required_margin`)."""


@dataclass(frozen=True)
class ReanalysisBasis:
    """Reduced basis for large changes of structural scale factors.

    Attributes
    ----------
    sens : the FE sensitivities the basis was built from (nominal modes to ``complete_to_hz``)
    basis : the M-orthonormal basis of those modes and their derivatives
    complete_to_hz : every nominal mode below this frequency is in the basis, Hz
    """

    sens: FESensitivities
    basis: ReducedBasis
    complete_to_hz: float

    @property
    def fields(self) -> tuple[str, ...]:
        """The scale factors the basis can change."""
        return self.sens.fields


def required_margin(min_stiffness_scale: float) -> float:
    """Smallest basis margin for a stiffness scale factor ``s <= 1`` on part of K.

    With ``K(s) = K_rest + s K_part`` and both parts positive semi-definite, ``K(s) >= s K(1)``, so
    by Courant-Fischer every eigenvalue obeys ``lambda_k(s) >= s lambda_k(1)``: only nominal modes
    below ``f_max / sqrt(s)`` can fall below ``f_max``. Scales above 1 only raise the modes. The
    margin is ``1 / sqrt(s) - 1`` (0.118 for the thesis's 0.8).
    """
    if not 0 < min_stiffness_scale:
        raise DesignError(f"stiffness scale must be positive, got {min_stiffness_scale}")
    return max(0.0, 1.0 / np.sqrt(min_stiffness_scale) - 1.0)


def reanalysis_basis(
    model,
    fields: Sequence[str],
    margin: float = BASIS_MARGIN,
    solver: str | None = None,
    cache_dir=None,
    drop_tol: float = DROP_TOL,
) -> ReanalysisBasis:
    """Reduced basis of the nominal modes up to ``(1 + margin) f_max`` and their derivatives.

    Modes that start above ``f_max`` come into the band when the structure softens; a basis of
    the modes below ``f_max`` alone cannot represent them (measured on the nominal model: at -20 %
    truss modulus 7 of 563 modes, 258-278 Hz, missed the 0.5 % criterion with ``margin=0``; with
    0.15 all are within 2.8e-6 of a full re-solve). ``drop_tol``: how much of the derivatives'
    complement to the modes the basis keeps (`models.structure.reduced.orthonormal_complement`,
    which lists its measured effect). ``solver`` and ``cache_dir`` as in
    `structural_solution`; ``model`` is a `tpf_sci.model.simulation.TPFModel`. With ``solver=None``
    the FE solution, the sensitivities and the basis are all cached (`tpf_sci.studies.basis_cache`):
    a second call reads them in seconds.
    """
    if not margin >= 0:
        raise DesignError(f"basis margin must be >= 0, got {margin}")
    check_drop_tol(drop_tol)  # named errors before the FE solve
    for field in fields:
        scaled(model.design, model.constants, field, 1.0)
    cutoff = (1.0 + margin) * model.constants.f_max_hz
    constants = dataclasses.replace(model.constants, f_max_hz=cutoff)
    solution = structural_solution(
        model.design, constants, model.options.structure, solver, cache_dir
    )
    cache = solver is None
    sens = fe_sensitivities(
        with_solution(model, solution), fields, cache=cache, cache_dir=cache_dir
    )
    if not cache:
        return ReanalysisBasis(sens, reduced_basis(sens, solution.modes, drop_tol), cutoff)
    sens_key = basis_cache.sensitivities_key(solution, fields, SENS_STEP)
    key = basis_cache.basis_key(sens_key, cutoff, drop_tol)
    basis = load_or_build(
        "basis",
        key,
        cache_dir,
        basis_cache.load_basis,
        lambda: reduced_basis(sens, solution.modes, drop_tol),
        basis_cache.save_basis,
    )
    return ReanalysisBasis(sens, basis, cutoff)


def reduced_basis(sens: FESensitivities, modes: Modes, drop_tol: float = DROP_TOL) -> ReducedBasis:
    """Reduced basis of the nominal modes and their derivatives for every field of ``sens``
    (``drop_tol`` as in `models.structure.reduced.ReducedBasis.from_modes`)."""
    m = sens.matrices
    return ReducedBasis.from_modes(
        m.K,
        m.M,
        sens.shapes,
        [s.d_shapes for s in sens.modal],
        list(sens.dK),
        list(sens.dM),
        modes.n_rigid,
        drop_tol,
    )


@dataclass(frozen=True)
class PlantBasis:
    """A `ReanalysisBasis` cut to what the plant needs, the shared data of a study.

    Attributes
    ----------
    fields : the scale factors
    basis : the projected matrices, with ``V`` the basis rows at the plant's nodes only
    nodes : node ids of those rows (6 DOF each)
    d_inertia : (n_fields, 3) d(principal inertia)/ds, kg m^2
    complete_to_hz : every nominal mode below this frequency is in the basis, Hz
    """

    fields: tuple[str, ...]
    basis: ReducedBasis
    nodes: tuple[int, ...]
    d_inertia: np.ndarray
    complete_to_hz: float


def plant_basis(model, basis: ReanalysisBasis) -> PlantBasis:
    """The basis rows at the plant's nodes (``T[rows] V``, formed once)."""
    inputs, outputs = _plant_nodes(model)
    nodes = tuple(dict.fromkeys([*inputs.values(), *outputs.values()]))
    full = model.solution.modes
    rows = [full.row(n, k) for n in nodes for k in range(6)]
    b = basis.basis
    V = basis.sens.matrices.T[rows] @ b.V
    return PlantBasis(
        basis.fields,
        ReducedBasis(V, b.k0, b.m0, b.dk, b.dm, b.n_rigid),
        nodes,
        basis.sens.d_inertia,
        basis.complete_to_hz,
    )


def plant_modes(plant: PlantBasis, ds: Sequence[float], f_max_hz: float) -> Modes:
    """Modes at scale factors ``1 + ds`` up to ``f_max_hz``, shapes at ``plant.nodes``."""
    lam, shapes = plant.basis.eigen_shapes(ds, lambda_max=(2 * np.pi * f_max_hz) ** 2)
    omega = np.sign(lam) * np.sqrt(np.abs(lam))  # as `ReducedModes.omega`
    return Modes(omega / (2 * np.pi), omega, shapes, plant.nodes, plant.basis.n_rigid)


def reduced_modes(
    model,
    basis: ReanalysisBasis,
    ds: Sequence[float],
    f_max_hz: float | None = None,
) -> Modes:
    """Modes at scale factors ``1 + ds`` (one per ``basis.fields``) from the reduced basis, up to
    ``f_max_hz`` (default the model's), shapes at the plant's nodes only (a `Modes` whose
    ``node_ids`` are those nodes). Many points: `plant_basis` once, then `plant_modes`."""
    f_max = model.constants.f_max_hz if f_max_hz is None else f_max_hz
    return plant_modes(plant_basis(model, basis), ds, f_max)
