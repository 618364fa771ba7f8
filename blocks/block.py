"""Blocks: named input/output ports, a linear realization, a frequency response, parameters.

Every block maps the concatenation of its input ports' signals (in port order) to the
concatenation of its output ports' signals. Its frequency response ``response(f_hz)`` is a complex
array ``(n_freq, n_out, n_in)`` evaluated at ``s = 2 pi j f``. Its state-space realization (when it
has one) is a `control.StateSpace` whose signals are named ``block:port:label`` (python-control
reserves '.' for ``system.signal``; elsewhere in the API ports are referred to as ``block.port``).

Perturbable parameters are named floats; ``with_parameters(**values)`` returns a new block and
``response_derivative(f_hz, name)`` the derivative of the response with respect to one of them
(analytic where the block provides it, central differences otherwise).
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from blocks.ports import Port
from blocks.spectra import Spectrum, check_frequencies

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "Block",
    "BlockError",
    "ChannelFilter",
    "FrequencyBlock",
    "GainBlock",
    "SourceBlock",
    "StateSpaceBlock",
    "SumBlock",
]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class BlockError(ValueError):
    """A block is malformed or asked for something it cannot give; the message names it."""


class Block(ABC):
    """Base class of all blocks.

    Parameters
    ----------
    name : str
        Unique identifier of the block in a diagram.
    inputs, outputs : sequence of Port
        Input and output ports, in order.
    parameters : mapping of str to float, optional
        Perturbable parameters and their current values.
    """

    is_source: bool = False

    def __init__(
        self,
        name: str,
        inputs: Sequence[Port],
        outputs: Sequence[Port],
        parameters: Mapping[str, float] | None = None,
    ) -> None:
        if not isinstance(name, str) or not _NAME.match(name):
            raise BlockError(f"block name must be an identifier, got {name!r}")
        self.name = name
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        for kind, ports in (("input", self.inputs), ("output", self.outputs)):
            names = [p.name for p in ports]
            if len(set(names)) != len(names):
                raise BlockError(f"block {name!r}: duplicate {kind} port names {names}")
            if any(not isinstance(p, Port) for p in ports):
                raise BlockError(f"block {name!r}: {kind} ports must be Port objects")
        if not self.outputs:
            raise BlockError(f"block {name!r} has no output port")
        self._parameters = {k: float(v) for k, v in (parameters or {}).items()}
        for key, value in self._parameters.items():
            if not np.isfinite(value):
                raise BlockError(f"block {name!r}: parameter {key!r} is not finite ({value})")

    # ----- ports and names -------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        """Total number of input signals."""
        return sum(p.size for p in self.inputs)

    @property
    def n_outputs(self) -> int:
        """Total number of output signals."""
        return sum(p.size for p in self.outputs)

    def input_port(self, name: str) -> Port:
        """The input port called ``name``."""
        return self._find(self.inputs, name, "input")

    def output_port(self, name: str) -> Port:
        """The output port called ``name``."""
        return self._find(self.outputs, name, "output")

    def _find(self, ports: tuple[Port, ...], name: str, kind: str) -> Port:
        for port in ports:
            if port.name == name:
                return port
        raise BlockError(
            f"block {self.name!r} has no {kind} port {name!r}; it has {[p.name for p in ports]}"
        )

    def input_offset(self, port: str) -> int:
        """Index of the first signal of an input port in the block's input vector."""
        return _offset(self.inputs, self.input_port(port))

    def output_offset(self, port: str) -> int:
        """Index of the first signal of an output port in the block's output vector."""
        return _offset(self.outputs, self.output_port(port))

    @property
    def input_names(self) -> list[str]:
        """Signal names ``block:port:label`` of all inputs, in order."""
        return [f"{self.name}:{p.name}:{lab}" for p in self.inputs for lab in p.labels]

    @property
    def output_names(self) -> list[str]:
        """Signal names ``block:port:label`` of all outputs, in order."""
        return [f"{self.name}:{p.name}:{lab}" for p in self.outputs for lab in p.labels]

    # ----- dynamics --------------------------------------------------------------------------
    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """Frequency response at ``f_hz`` (Hz), complex ``(n_freq, n_out, n_in)``."""
        f = check_frequencies(f_hz)
        H = self._response(f)
        if H.shape != (f.size, self.n_outputs, self.n_inputs):
            raise BlockError(
                f"block {self.name!r}: response has shape {H.shape}, expected "
                f"{(f.size, self.n_outputs, self.n_inputs)}"
            )
        return H

    @abstractmethod
    def _response(self, f: np.ndarray) -> np.ndarray: ...

    @property
    def has_statespace(self) -> bool:
        """Whether `statespace` gives a realization."""
        return True

    @property
    def feedthrough(self) -> bool:
        """Whether some input reaches an output instantly (nonzero D); used for loop checks."""
        return True

    def realization(self) -> tuple[np.ndarray, ...]:
        """``(A, B, C, D)`` as float arrays, without python-control (for poles and assembly)."""
        return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in self._realization())

    def statespace(self) -> ct.StateSpace:
        """State-space realization with signals named ``block:port:label``."""
        import control as ct

        A, B, C, D = self.realization()
        return ct.ss(A, B, C, D, inputs=self.input_names, outputs=self.output_names, name=self.name)

    def _realization(self) -> tuple[np.ndarray, ...]:
        raise BlockError(
            f"block {self.name!r} ({type(self).__name__}) is defined in the frequency domain "
            "only and has no state-space realization"
        )

    # ----- parameters ------------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """Perturbable parameters and their values (a copy)."""
        return dict(self._parameters)

    def with_parameters(self, **values: float) -> Block:
        """A new block with some parameters changed."""
        unknown = set(values) - set(self._parameters)
        if unknown:
            raise BlockError(
                f"block {self.name!r} has no parameter(s) {sorted(unknown)}; it has "
                f"{sorted(self._parameters)}"
            )
        params = {**self._parameters, **{k: float(v) for k, v in values.items()}}
        return self._rebuild(params)

    def _rebuild(self, params: dict[str, float]) -> Block:
        raise BlockError(f"block {self.name!r} has no perturbable parameters")

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        """d response / d parameter at ``f_hz``, complex ``(n_freq, n_out, n_in)``.

        The default is a central difference with relative step 1e-6; blocks override it with
        an analytic derivative where they can.
        """
        if parameter not in self._parameters:
            raise BlockError(f"block {self.name!r} has no parameter {parameter!r}")
        p = self._parameters[parameter]
        h = 1e-6 * max(abs(p), 1e-12)
        plus = self.with_parameters(**{parameter: p + h}).response(f_hz)
        minus = self.with_parameters(**{parameter: p - h}).response(f_hz)
        return (plus - minus) / (2 * h)

    def contracted_response_derivative(
        self, f_hz: np.ndarray, parameters: Sequence[str], left: np.ndarray, right: np.ndarray
    ) -> np.ndarray:
        """``Re sum_f sum_pq left[f, i, p] dH_pq(f) right[f, q, i]`` per parameter.

        The RMS gradient (`blocks.sensitivity.rms_gradient`) needs a block's response
        derivative ``dH`` only through this contraction. The default forms each ``dH`` by
        `response_derivative`; a block whose derivative is structured (e.g. a modal plant)
        overrides it to contract before forming ``dH``.

        Parameters
        ----------
        f_hz : (nf,) frequencies, Hz
        parameters : names of the block's parameters
        left : (nf, n, n_out) complex
            Rows to contract with the block's outputs (quadrature weights included).
        right : (nf, n_in, n) complex
            Columns to contract with the block's inputs.

        Returns
        -------
        (n, len(parameters)) float, in the units of ``left``, ``right`` and the response per
        parameter unit
        """
        out = np.empty((left.shape[1], len(parameters)))
        for k, parameter in enumerate(parameters):
            dH = self.response_derivative(f_hz, parameter)
            out[:, k] = np.einsum("fip,fpq,fqi->i", left, dH, right, optimize=True).real
        return out

    def __repr__(self) -> str:
        ins = ", ".join(f"{p.name}[{p.size}]" for p in self.inputs)
        outs = ", ".join(f"{p.name}[{p.size}]" for p in self.outputs)
        return f"{type(self).__name__}({self.name!r}: ({ins}) -> ({outs}))"


def _offset(ports: tuple[Port, ...], port: Port) -> int:
    offset = 0
    for p in ports:
        if p is port:
            return offset
        offset += p.size
    raise AssertionError("port not in block")


def statespace_response(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, f: np.ndarray
) -> np.ndarray:
    """``C (sI - A)^-1 B + D`` at ``s = 2 pi j f`` via a Hessenberg form of A (small systems)."""
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D, (f.size, *D.shape)).astype(complex)
    H, Q = scipy.linalg.hessenberg(A, calc_q=True)
    Bq, Cq = Q.T @ B, C @ Q
    s = 2j * np.pi * f
    out = np.empty((f.size, C.shape[0], B.shape[1]), dtype=complex)
    eye = np.eye(n)
    for k, sk in enumerate(s):
        out[k] = Cq @ np.linalg.solve(sk * eye - H, Bq) + D
    return out


class StateSpaceBlock(Block):
    """A block given by a state-space model.

    Parameters
    ----------
    name : str
    sys : control.StateSpace or tuple (A, B, C, D)
        Realization; its dimensions must match the ports.
    inputs, outputs : sequence of Port
    """

    def __init__(
        self,
        name: str,
        sys: ct.StateSpace | tuple[np.ndarray, ...],
        inputs: Sequence[Port],
        outputs: Sequence[Port],
    ) -> None:
        import control as ct

        super().__init__(name, inputs, outputs)
        if isinstance(sys, ct.StateSpace):
            A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
        else:
            A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in sys)
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
            raise BlockError(f"block {name!r}: inconsistent A, B, C shapes")
        if D.shape != (self.n_outputs, self.n_inputs) or B.shape[1] != self.n_inputs:
            raise BlockError(
                f"block {name!r}: realization is {D.shape[0]}x{B.shape[1]} but ports are "
                f"{self.n_outputs}x{self.n_inputs}"
            )
        self.A, self.B, self.C, self.D = A, B, C, D

    @property
    def feedthrough(self) -> bool:
        return bool(np.any(self.D != 0))

    def _realization(self) -> tuple[np.ndarray, ...]:
        return self.A, self.B, self.C, self.D

    def _response(self, f: np.ndarray) -> np.ndarray:
        return statespace_response(self.A, self.B, self.C, self.D, f)


class GainBlock(Block):
    """A static gain ``y = K u`` (e.g. the optical sensitivity matrix).

    Parameters
    ----------
    matrix : array ``(n_out, n_in)``
        Gain, in output units per input unit.
    """

    def __init__(
        self, name: str, matrix: np.ndarray, inputs: Sequence[Port], outputs: Sequence[Port]
    ) -> None:
        super().__init__(name, inputs, outputs)
        K = np.atleast_2d(np.asarray(matrix, dtype=float))
        if K.shape != (self.n_outputs, self.n_inputs):
            raise BlockError(
                f"block {name!r}: gain is {K.shape} but ports are {self.n_outputs}x{self.n_inputs}"
            )
        if not np.all(np.isfinite(K)):
            raise BlockError(f"block {name!r}: gain has non-finite entries")
        self.matrix = K

    @property
    def feedthrough(self) -> bool:
        return bool(np.any(self.matrix != 0))

    def _realization(self) -> tuple[np.ndarray, ...]:
        return (
            np.zeros((0, 0)),
            np.zeros((0, self.n_inputs)),
            np.zeros((self.n_outputs, 0)),
            self.matrix,
        )

    def _response(self, f: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.matrix, (f.size, *self.matrix.shape)).astype(complex)


class SumBlock(GainBlock):
    """Signed sum of input ports with equal signals: ``y = sum_k sign_k u_k``.

    Parameters
    ----------
    inputs : sequence of Port
        Ports with identical labels and units.
    output : Port
        Port with the same labels.
    signs : sequence of float, optional
        One sign (or weight) per input port; default all +1.
    """

    def __init__(
        self,
        name: str,
        inputs: Sequence[Port],
        output: Port,
        signs: Sequence[float] | None = None,
    ) -> None:
        signs = [1.0] * len(inputs) if signs is None else list(signs)
        if len(signs) != len(inputs):
            raise BlockError(f"block {name!r}: {len(signs)} signs for {len(inputs)} inputs")
        for port in inputs:
            if port.labels != output.labels or port.units != output.units:
                raise BlockError(
                    f"block {name!r}: input port {port.name!r} signals {port.labels} do not "
                    f"match output {output.labels}"
                )
        eye = np.eye(output.size)
        super().__init__(name, np.hstack([s * eye for s in signs]), inputs, [output])


class ChannelFilter(Block):
    """The same SISO rational filter applied to every channel of one port.

    Subclasses give the numerator and denominator coefficients (highest power first, in s with
    s in rad/s) as functions of the parameters, and their derivatives for analytic gradients.

    Parameters
    ----------
    name : str
    port_in, port_out : Port
        Input and output ports with the same number of signals.
    parameters : mapping
        The filter's parameters.
    """

    def __init__(
        self, name: str, port_in: Port, port_out: Port, parameters: Mapping[str, float]
    ) -> None:
        super().__init__(name, [port_in], [port_out], parameters)
        if port_in.size != port_out.size:
            raise BlockError(f"block {name!r}: input and output ports differ in size")
        self._validate(self._parameters)

    def _validate(self, params: dict[str, float]) -> None:
        """Raise `BlockError` naming a bad parameter value."""

    @abstractmethod
    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator coefficients, highest power of s first."""

    def coefficient_derivatives(self, parameter: str) -> tuple[np.ndarray, np.ndarray]:
        """Derivatives of numerator and denominator coefficients w.r.t. a parameter."""
        raise NotImplementedError

    def _rebuild(self, params: dict[str, float]) -> Block:
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._validate(params)
        new._parameters = params
        return new

    def scalar_response(self, f: np.ndarray) -> np.ndarray:
        """The SISO response h(2 pi j f), complex ``(n_freq,)``."""
        num, den = self.coefficients()
        s = 2j * np.pi * f
        return np.polyval(num, s) / np.polyval(den, s)

    def _response(self, f: np.ndarray) -> np.ndarray:
        return self.scalar_response(f)[:, None, None] * np.eye(self.n_inputs)[None]

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        if parameter not in self._parameters:
            raise BlockError(f"block {self.name!r} has no parameter {parameter!r}")
        try:
            dnum, dden = self.coefficient_derivatives(parameter)
        except NotImplementedError:
            return super().response_derivative(f_hz, parameter)
        f = check_frequencies(f_hz)
        num, den = self.coefficients()
        s = 2j * np.pi * f
        n, d = np.polyval(num, s), np.polyval(den, s)
        dh = (np.polyval(dnum, s) * d - n * np.polyval(dden, s)) / d**2
        return dh[:, None, None] * np.eye(self.n_inputs)[None]

    @property
    def feedthrough(self) -> bool:
        num, den = self.coefficients()
        return len(np.trim_zeros(num, "f")) >= len(np.trim_zeros(den, "f"))

    def _realization(self) -> tuple[np.ndarray, ...]:
        eye = np.eye(self.n_inputs)
        return tuple(np.kron(eye, m) for m in controllable_form(*self.coefficients()))


def controllable_form(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of the proper SISO ``num(s) / den(s)`` (coefficients, highest power
    first) in controllable canonical form."""
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    n = den.size - 1
    if den.size == 0 or num.size > den.size:
        raise BlockError(f"transfer function {num} / {den} is not proper")
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    den = den / den[0]
    D = np.array([[num[0]]])
    rest = num[1:] - num[0] * den[1:]
    A = np.zeros((n, n))
    if n:
        A[0] = -den[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    if n:
        B[0, 0] = 1.0
    return A, B, rest[None, :], D


@dataclass(frozen=True)
class Realization:
    """A state-space realization as arrays (what `SourceBlock` needs of a shaping filter)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def ninputs(self) -> int:
        return self.B.shape[1]

    @property
    def noutputs(self) -> int:
        return self.C.shape[0]


class FrequencyBlock(Block):
    """A block known only by its frequency response (no state-space realization).

    Parameters
    ----------
    func : callable
        ``func(f_hz) -> (n_freq, n_out, n_in)`` complex.
    feedthrough : bool
        Whether the block has direct feedthrough (for algebraic-loop checks); default True.
    """

    def __init__(
        self,
        name: str,
        func: Callable[[np.ndarray], np.ndarray],
        inputs: Sequence[Port],
        outputs: Sequence[Port],
        feedthrough: bool = True,
    ) -> None:
        super().__init__(name, inputs, outputs)
        self.func = func
        self._feedthrough = feedthrough

    @property
    def has_statespace(self) -> bool:
        return False

    @property
    def feedthrough(self) -> bool:
        return self._feedthrough

    def _response(self, f: np.ndarray) -> np.ndarray:
        return np.asarray(self.func(f), dtype=complex)


def _is_factory(shaping: object) -> bool:
    """A zero-argument filter factory, not a filter (python-control systems are callable)."""
    return callable(shaping) and not hasattr(shaping, "A")


class SourceBlock(Block):
    """An exogenous stochastic signal: no inputs, one output port, a one-sided PSD.

    The frequency-domain engine uses ``spectrum`` exactly. For `Diagram.to_statespace`, the
    source is realised by its shaping filter ``shaping`` driven by unit white noise: each of its
    inputs (named ``source:w:<k>``) has one-sided PSD 1 per Hz, so that the shaping filter's
    output PSD is ``G(f) G(f)^H`` and should equal ``spectrum``.

    Parameters
    ----------
    name : str
    output : Port
    spectrum : Spectrum
        One-sided PSD of the output signals, per Hz.
    shaping : control.StateSpace, tuple (A, B, C, D) or callable, optional
        Shaping filter from unit white noise to ``output``; without it, the source has no state
        space. A zero-argument callable returning one is called on first use of `shaping`
        (a filter costly to fit, which the frequency-domain engine does not need).
    parameters : mapping, optional
        Perturbable parameters; ``rebuild(params)`` must then be given.
    rebuild : callable, optional
        ``rebuild(params) -> SourceBlock``.
    shaping_spectrum : Spectrum, optional
        The shaping filter's own PSD ``G G^H`` when the source knows a faster form of it than
        the realization's response (`blocks.shaping.shaping_spectrum` uses it).
    """

    is_source = True

    def __init__(
        self,
        name: str,
        output: Port,
        spectrum: Spectrum,
        shaping: ct.StateSpace | tuple[np.ndarray, ...] | Callable[[], object] | None = None,
        parameters: Mapping[str, float] | None = None,
        rebuild: Callable[[dict[str, float]], SourceBlock] | None = None,
        shaping_spectrum: Spectrum | None = None,
    ) -> None:
        super().__init__(name, [], [output], parameters)
        if not isinstance(spectrum, Spectrum):
            raise BlockError(f"source {name!r}: spectrum must be a blocks.spectra.Spectrum")
        if spectrum.size != output.size:
            raise BlockError(
                f"source {name!r}: spectrum has {spectrum.size} channels but port "
                f"{output.name!r} has {output.size} signals"
            )
        if shaping_spectrum is not None and (
            shaping is None or shaping_spectrum.size != output.size
        ):
            raise BlockError(
                f"source {name!r}: shaping_spectrum needs a shaping filter and "
                f"{output.size} channels"
            )
        self.spectrum = spectrum
        self._shaping_given = shaping
        self._shaping: ct.StateSpace | Realization | None = None
        if shaping is not None and not _is_factory(shaping):
            self._shaping = self._checked_shaping(shaping)
        self.shaping_spectrum = shaping_spectrum
        self._rebuild_func = rebuild

    @property
    def shaping(self) -> ct.StateSpace | Realization | None:
        """The shaping filter (built on first use when given as a callable), or None."""
        if self._shaping is None and self._shaping_given is not None:
            self._shaping = self._checked_shaping(self._shaping_given())
        return self._shaping

    def _checked_shaping(self, shaping: ct.StateSpace | tuple) -> ct.StateSpace | Realization:
        if isinstance(shaping, tuple):
            shaping = Realization(*(np.atleast_2d(np.asarray(m, dtype=float)) for m in shaping))
        if shaping.noutputs != self.n_outputs:
            raise BlockError(
                f"source {self.name!r}: shaping filter has {shaping.noutputs} outputs, expected "
                f"{self.n_outputs}"
            )
        return shaping

    @property
    def has_statespace(self) -> bool:
        return self._shaping_given is not None

    @property
    def feedthrough(self) -> bool:
        return False

    @property
    def noise_names(self) -> list[str]:
        """Names of the unit-white-noise inputs of the shaping filter."""
        n = 0 if self.shaping is None else self.shaping.ninputs
        return [f"{self.name}:w:{k}" for k in range(n)]

    def _response(self, f: np.ndarray) -> np.ndarray:
        return np.zeros((f.size, self.n_outputs, 0), dtype=complex)

    def _realization(self) -> tuple[np.ndarray, ...]:
        if self.shaping is None:
            raise BlockError(
                f"source {self.name!r} has no shaping filter, so no state-space realization"
            )
        s = self.shaping
        return s.A, s.B, s.C, s.D

    def statespace(self) -> ct.StateSpace:
        """The shaping filter, inputs ``source:w:<k>`` (unit white), outputs on the port."""
        import control as ct

        A, B, C, D = self.realization()
        return ct.ss(A, B, C, D, inputs=self.noise_names, outputs=self.output_names, name=self.name)

    def _rebuild(self, params: dict[str, float]) -> Block:
        if self._rebuild_func is None:
            raise BlockError(f"source {self.name!r} has no perturbable parameters")
        return self._rebuild_func(params)

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        raise BlockError(
            f"source {self.name!r}: use spectrum derivatives, not response derivatives"
        )

    def spectrum_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        """d spectrum / d parameter by central differences (relative step 1e-6)."""
        if parameter not in self._parameters:
            raise BlockError(f"source {self.name!r} has no parameter {parameter!r}")
        p = self._parameters[parameter]
        h = 1e-6 * max(abs(p), 1e-12)
        plus = self.with_parameters(**{parameter: p + h}).spectrum(f_hz)
        minus = self.with_parameters(**{parameter: p - h}).spectrum(f_hz)
        return (plus - minus) / (2 * h)
