"""Transfer functions of a :class:`LinearModel`: every input->output entry, full and minimal.

The *full* form of an entry is what MATLAB's ``tf(ss)`` prints (thesis Fig. 3.14): the common
denominator is the characteristic polynomial of ``A``. The *minimal* form cancels the pole-zero
pairs of modes the entry cannot see (e.g. the decoupled height loop in the pitch channel).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.signal

from recoilctl.linearize.linear_model import LinearModel
from recoilctl.ocp.signals import Signal, index_of

COEFF_TOL = 1e-10
"""Coefficients at most this times the polynomial's scale are rounding noise (see
:func:`transfer_matrix`); ss2tf leaves noise of a few 1e-15 of that scale."""


@dataclass(frozen=True)
class Polynomials:
    """A SISO rational function :math:`N(s)/D(s)`.

    Parameters
    ----------
    num, den : tuple of float
        Coefficients in descending powers of :math:`s`; ``num == (0.0,)`` for a zero entry.
    """

    num: tuple[float, ...]
    den: tuple[float, ...]

    @property
    def is_zero(self) -> bool:
        """Whether the function is identically zero."""
        return not any(self.num)

    @property
    def order(self) -> int:
        """Degree of the denominator (number of poles)."""
        return len(self.den) - 1

    @property
    def relative_degree(self) -> int | None:
        """Pole excess ``deg D - deg N``; ``None`` for the zero function."""
        return None if self.is_zero else len(self.den) - len(self.num)

    def poles(self) -> np.ndarray:
        """Roots of the denominator [1/s], sorted by real part then imaginary part."""
        p = np.roots(self.den)
        return p[np.lexsort((p.imag, p.real))]

    def zeros(self) -> np.ndarray:
        """Roots of the numerator [1/s] (empty for a constant or zero numerator)."""
        return np.roots(self.num) if not self.is_zero else np.array([], dtype=complex)

    def to_control(self, *, input: str = "u", output: str = "y") -> control.TransferFunction:
        """The function as a continuous-time ``control.TransferFunction``."""
        return control.tf(list(self.num), list(self.den), dt=0, inputs=input, outputs=output)


@dataclass(frozen=True)
class TransferEntry:
    """One input->output channel of a :class:`LinearModel`.

    Parameters
    ----------
    input, output : Signal
        The channel's input and output (units of the gain: ``output.unit / input.unit``).
    full : Polynomials
        Common-denominator form, denominator :math:`\\det(sI - A)` (thesis Fig. 3.14).
    minimal : Polynomials
        ``full`` with cancelling pole-zero pairs removed.
    """

    input: Signal
    output: Signal
    full: Polynomials
    minimal: Polynomials

    def to_control(self, *, form: str = "minimal") -> control.TransferFunction:
        """The ``"minimal"`` or ``"full"`` form as a named ``control.TransferFunction``."""
        if form not in ("minimal", "full"):
            raise ValueError(f"form must be 'minimal' or 'full' (got {form!r})")
        return getattr(self, form).to_control(input=self.input.name, output=self.output.name)


@dataclass(frozen=True)
class TransferMatrix:
    """All input->output entries of a linear model.

    Parameters
    ----------
    entries : tuple of TransferEntry
        Row-major: for each output, every input in ``linear_model.inputs`` order.
    linear_model : LinearModel
        The model the entries were computed from.
    tol : float or None
        Pole-zero cancellation tolerance used for the minimal forms (see
        :func:`transfer_matrix`).
    """

    entries: tuple[TransferEntry, ...]
    linear_model: LinearModel
    tol: float | None

    def entry(self, input_name: str, output_name: str) -> TransferEntry:
        """The entry from the input called ``input_name`` to the output ``output_name``.

        Raises
        ------
        KeyError
            If either name is unknown; the message lists the valid names.
        """
        lin = self.linear_model
        i = index_of(lin.outputs, output_name)
        j = index_of(lin.inputs, input_name)
        return self.entries[i * len(lin.inputs) + j]


def _strip(coeffs: np.ndarray) -> np.ndarray:
    """Drop leading zero coefficients (keeping one for the zero polynomial)."""
    nz = np.flatnonzero(coeffs)
    return coeffs[nz[0]:] if nz.size else np.zeros(1)


def _chop(coeffs: np.ndarray, scale: float, tol: float) -> np.ndarray:
    """Set coefficients at most ``tol * scale`` in magnitude to zero."""
    return np.where(np.abs(coeffs) <= tol * scale, 0.0, coeffs)


def _full_entry(lin: LinearModel, den: np.ndarray, i: int, j: int, coeff_tol: float
                ) -> Polynomials:
    b, c, d = lin.B[:, j], lin.C[i, :], float(lin.D[i, j])
    gain = np.linalg.norm(b) * np.linalg.norm(c)
    if gain == 0.0:
        num = d * den
    else:
        # ss2tf's numerator is det(sI - A + b c) - det(sI - A), so its rounding noise scales
        # with the coefficients of those polynomials, not with b and c: computing it for unit
        # b and c makes the noise comparable with the denominator's and the cut scale-free.
        unit, _ = scipy.signal.ss2tf(lin.A, (b / np.linalg.norm(b))[:, None],
                                     (c / np.linalg.norm(c))[None, :], np.zeros((1, 1)))
        unit = unit.ravel()
        scale = max(np.max(np.abs(unit)), np.max(np.abs(den)))
        num = gain * _chop(unit, scale, coeff_tol) + d * den
    return Polynomials(num=tuple(float(v) for v in _strip(num)),
                       den=tuple(float(v) for v in den))


def _minimal(full: Polynomials, tol: float | None) -> Polynomials:
    if full.is_zero:
        return Polynomials(num=(0.0,), den=(1.0,))
    # TransferFunction.minreal cancels each zero against the nearest pole within tol; it is
    # adequate here because _full_entry has already removed the rounding noise that would
    # otherwise scatter multiple roots at s = 0 (open-loop integrators) apart.
    red = control.tf(list(full.num), list(full.den)).minreal(tol)
    num = np.atleast_1d(red.num_array[0, 0]).astype(float)
    den = np.atleast_1d(red.den_array[0, 0]).astype(float)
    return Polynomials(num=tuple(float(v) for v in num / den[0]),
                       den=tuple(float(v) for v in den / den[0]))


def transfer_matrix(lin: LinearModel, *, tol: float | None = None,
                    coeff_tol: float = COEFF_TOL) -> TransferMatrix:
    """Every ``lin.inputs`` -> ``lin.outputs`` transfer function, full and minimal.

    .. math::
        G_{ij}(s) = c_i (sI - A)^{-1} b_j + d_{ij}
                  = \\frac{N_{ij}(s)}{\\det(sI - A)}

    The full numerators come from ``scipy.signal.ss2tf``; the minimal forms from
    ``control.TransferFunction.minreal``.

    Parameters
    ----------
    lin : LinearModel
        Open- or closed-loop linear model (closed loop its inputs are the recoil channels).
    tol : float or None
        Pole-zero cancellation distance [rad/s] for ``minreal``. ``None`` (default) uses
        python-control's relative rule: a zero :math:`z` cancels a pole closer than
        :math:`1000 \\max(\\epsilon, \\sqrt{\\epsilon}\\,|z|) \\approx 1.5\\cdot10^{-5}|z|`.
    coeff_tol : float
        Rounding-noise cut: the characteristic polynomial's coefficients at most
        ``coeff_tol`` times its largest, and each numerator's (computed for unit-norm
        :math:`b_j`, :math:`c_i`) at most ``coeff_tol`` times the largest coefficient of that
        numerator and the denominator, are set to zero; leading zeros are then dropped. An
        entry whose numerator vanishes is the zero function ``num == (0.0,)``, minimal
        ``den == (1.0,)``.
    """
    raw = np.atleast_1d(np.poly(lin.A)).real
    den = _strip(_chop(raw, np.max(np.abs(raw)), coeff_tol))
    entries = []
    for i, out in enumerate(lin.outputs):
        for j, inp in enumerate(lin.inputs):
            full = _full_entry(lin, den, i, j, coeff_tol)
            entries.append(TransferEntry(input=inp, output=out, full=full,
                                         minimal=_minimal(full, tol)))
    return TransferMatrix(entries=tuple(entries), linear_model=lin, tol=tol)


def impulse(entry: TransferEntry, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Impulse response of the entry's minimal form (same as the full form's: the cancelled
    modes are unobservable or uncontrollable in this channel, and fewer states are better
    conditioned).

    Parameters
    ----------
    entry : TransferEntry
        The channel.
    t : numpy.ndarray
        Evenly spaced times [s] starting at 0.

    Returns
    -------
    t, y : numpy.ndarray
        Times [s] and response [``output.unit`` per ``input.unit``·s].
    """
    res = control.impulse_response(entry.to_control(form="minimal"), T=np.asarray(t, float))
    return np.asarray(res.time), np.asarray(res.outputs).ravel()


def step(entry: TransferEntry, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit-step response of the entry's minimal form (see :func:`impulse`).

    Returns
    -------
    t, y : numpy.ndarray
        Times [s] and response [``output.unit`` per ``input.unit``].
    """
    res = control.step_response(entry.to_control(form="minimal"), T=np.asarray(t, float))
    return np.asarray(res.time), np.asarray(res.outputs).ravel()

