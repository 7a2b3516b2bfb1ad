"""Transfer functions of a :class:`LinearModel`: every input->output entry, full and minimal.

The *full* form of an entry is what MATLAB's ``tf(ss)`` prints (thesis Fig. 3.14): the common
denominator is the characteristic polynomial of ``A``. The *minimal* form cancels the pole-zero
pairs of modes the entry cannot see (e.g. the decoupled height loop in the pitch channel).

**Rounding noise.** :math:`\\det(sI - A) = \\sum_{k=0}^{n} a_k s^{n-k}` is expanded from the
eigenvalues, which LAPACK returns exact for :math:`\\tilde A + E`, :math:`\\tilde A = T^{-1} A T`
balanced (``scipy.linalg.matrix_balance``), :math:`\\lVert E \\rVert_2` a few
:math:`\\epsilon\\,\\omega`, :math:`\\omega = \\lVert \\tilde A \\rVert_2` [1/s]. What that does
to :math:`a_k` depends on :math:`k`: to first order
:math:`\\delta a_k = -\\operatorname{tr}(B_{k-1} E)` with
:math:`\\operatorname{adj}(sI - A) = \\sum_k B_{k-1} s^{n-k}` (Jacobi's formula), and a multiple
root at :math:`s = 0` (integrators, a Jordan chain of length :math:`m`) scatters into roots of
size :math:`\\epsilon^{1/m}\\omega` whose products fill the trailing coefficients. Each
coefficient's noise scale is therefore measured, first order and beyond, with perturbations
of size ``coeff_tol`` (far above :math:`\\epsilon`):

.. math::
    \\sigma_k = \\max_{t=1..P} \\bigl| a_k(\\tilde A + E_t) - a_k(A) \\bigr|,\\quad
    \\lVert E_t \\rVert_2 = \\mathtt{coeff\\_tol}\\,\\omega,\\qquad
    a_k \\leftarrow 0 \\ \\text{if}\\ |a_k| \\le \\sigma_k,

:math:`E_t` :data:`PROBES` seeded Gaussian directions. :math:`a_0 = 1` never moves: the monic
leading coefficient is never cut. Over the plants and thesis models the kept coefficients
stand above :math:`6\\cdot10^4\\sigma_k`, the cut ones below :math:`5\\cdot10^{-6}\\sigma_k`
(planar6dof: a stiff mount beside six rigid-body integrators, coefficients spanning
:math:`10^{15}`). A scale fixed by :math:`\\omega` alone cannot do this: against
:math:`\\binom{n}{k}\\omega^k`, the largest :math:`|a_k|` of any spectrum within
:math:`\\omega`, quad3d's last coefficient (drag poles at 0.11 1/s beside lag poles at 50 1/s)
is :math:`10^{-12}` of it, barely above that scale's worst-case noise, about :math:`n\\epsilon`.

**Numerators.** With relative degree :math:`r`, leading Markov parameter
:math:`h = c A^{r-1} b` (the first :math:`c A^m b` above ``coeff_tol`` times its rounding
bound :math:`|c|\\,|A|^m |b|`) and the zero-dynamics matrix :math:`A_K = A - b\\, c A^r / h`,
the matrix determinant lemma gives

.. math::
    \\det(sI - A_K) = \\det(sI - A)\\bigl(1 + c A^r (sI - A)^{-1} b / h\\bigr)
                    = s^r N(s) / h,\\qquad N(s) = c \\operatorname{adj}(sI - A)\\, b:

:math:`N` is :math:`h` times a characteristic polynomial, last :math:`r` coefficients dropped,
cut by the same rule. :math:`A_K` is formed in :math:`A`'s balanced coordinates, where it stays
about as well scaled as :math:`\\tilde A` (balanced afresh it need not), with the entries of it
and of :math:`c A^r` at most ``coeff_tol`` times their rounding bounds set to zero.
``scipy.signal.ss2tf``'s
:math:`\\det(sI - A + bc) - \\det(sI - A)` instead buries a weak channel's leading
coefficients (quad3d's squared rotor speed -> height) in the two determinants' noise. A
feedthrough adds :math:`d \\det(sI - A)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from recoilctl.linearize.linear_model import LinearModel
from recoilctl.ocp.plants.signals import Signal, index_of

COEFF_TOL = 1e-10
"""Relative size of the perturbations that tell rounding noise from coefficients (module
docstring); the eigensolver's own backward error is a few 1e-16."""
PROBES = 3
"""Number of pseudo-random perturbations per characteristic polynomial (seeded: the result is
reproducible)."""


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


def _poly(a: np.ndarray) -> np.ndarray:
    """Coefficients of :math:`\\det(sI - A)`, descending, expanded from the eigenvalues."""
    return np.atleast_1d(np.poly(np.linalg.eigvals(a))).real


def _char_poly(a: np.ndarray, coeff_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of :math:`\\det(sI - A)` and their noise scales :math:`\\sigma_k`: the
    largest change of each under :data:`PROBES` perturbations of the balanced ``A`` of norm
    ``coeff_tol`` :math:`\\lVert \\tilde A \\rVert_2` (module docstring)."""
    balanced = scipy.linalg.matrix_balance(a)[0]
    size = coeff_tol * np.linalg.norm(balanced, 2)
    coeffs = _poly(a)
    rng = np.random.default_rng(0)
    sigma = np.zeros_like(coeffs)
    for _ in range(PROBES):
        e = rng.standard_normal(a.shape)
        moved = _poly(balanced + size / np.linalg.norm(e, 2) * e)
        sigma = np.maximum(sigma, np.abs(moved - coeffs))
    return coeffs, sigma


def _chop(values: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Set the values at most their noise in magnitude to zero."""
    return np.where(np.abs(values) <= noise, 0.0, values)


def _numerator(a: np.ndarray, b: np.ndarray, c: np.ndarray, coeff_tol: float) -> np.ndarray:
    """Numerator :math:`c\\,\\operatorname{adj}(sI - A)\\,b` of a strictly proper channel,
    from its leading Markov parameter and zero dynamics (module docstring); ``(0.0,)`` for
    the zero function."""
    n = a.shape[0]
    row, row_bound = c, np.abs(c)
    for relative_degree in range(1, n + 1):
        lead = row @ b
        if abs(lead) > coeff_tol * (row_bound @ np.abs(b)):
            break
        row, row_bound = row @ a, row_bound @ np.abs(a)
    else:
        return np.zeros(1)
    row, row_bound = row @ a, row_bound @ np.abs(a)
    gain = _chop(row, coeff_tol * row_bound) / lead
    zero_dynamics = _chop(a - np.outer(b, gain),
                          coeff_tol * (np.abs(a) + np.outer(np.abs(b), row_bound / abs(lead))))
    coeffs, sigma = _char_poly(zero_dynamics, coeff_tol)
    return _chop(lead * coeffs, abs(lead) * sigma)[:n + 1 - relative_degree]


def _minimal(full: Polynomials, tol: float | None) -> Polynomials:
    if full.is_zero:
        return Polynomials(num=(0.0,), den=(1.0,))
    # TransferFunction.minreal cancels each zero against the nearest pole within tol; it is
    # adequate here because transfer_matrix has already removed the rounding noise that would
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

    The full forms are computed and rounding noise is cut as the module docstring derives;
    the minimal forms come from ``control.TransferFunction.minreal``.

    Parameters
    ----------
    lin : LinearModel
        Open- or closed-loop linear model (closed loop its inputs are the recoil channels).
    tol : float or None
        Pole-zero cancellation distance [rad/s] for ``minreal``. ``None`` (default) uses
        python-control's relative rule: a zero :math:`z` cancels a pole closer than
        :math:`1000 \\max(\\epsilon, \\sqrt{\\epsilon}\\,|z|) \\approx 1.5\\cdot10^{-5}|z|`.
    coeff_tol : float
        Relative size of the perturbations that tell rounding noise from coefficients,
        ``0 <= coeff_tol < 1`` (module docstring). A coefficient that they move by more than
        its own magnitude is set to zero; so is a Markov parameter or an entry of the
        zero-dynamics matrix at most ``coeff_tol`` times its rounding bound. The denominator
        keeps its degree :math:`n`; an entry whose numerator vanishes is the zero function
        ``num == (0.0,)``, minimal ``den == (1.0,)``.

    Raises
    ------
    ValueError
        If ``coeff_tol`` is outside ``[0, 1)``.
    """
    if not 0.0 <= coeff_tol < 1.0:
        raise ValueError(f"coeff_tol must be in [0, 1) (got {coeff_tol!r})")
    den = _chop(*_char_poly(lin.A, coeff_tol))
    balanced, t = scipy.linalg.matrix_balance(lin.A, separate=False)
    b, c = np.linalg.solve(t, lin.B), lin.C @ t
    entries = []
    for i, out in enumerate(lin.outputs):
        for j, inp in enumerate(lin.inputs):
            num = _numerator(balanced, b[:, j], c[i], coeff_tol)
            if lin.D[i, j]:
                num = np.polyadd(num, lin.D[i, j] * den)
            full = Polynomials(num=tuple(float(v) for v in num),
                               den=tuple(float(v) for v in den))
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

