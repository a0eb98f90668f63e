"""CasADi functions evaluated on numpy arrays with little overhead per call.

Calling a ``ca.Function`` from Python converts every numpy input to a ``DM`` and every
output back, and a keyword call of an ``nlpsol`` builds and reads dicts of them: for the
small functions of VO-MPC that costs more than the evaluation itself (a 614-element
parameter vector alone takes tens of µs to become a DM). :class:`NumericFunction` keeps
one CasADi ``FunctionBuffer`` per function, with preallocated float64 arrays for every
input and output, and evaluates through it: the same numerical routine on the same
numbers, so the outputs are bit for bit those of a ``DM`` call.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["NumericFunction", "as_input"]


class NumericFunction:
    """A dense-argument ``ca.Function`` evaluated through a ``FunctionBuffer``.

    Call it positionally, ``f(a, b)`` (like a ``ca.Function``), or by input name,
    ``f(x0=..., p=...)`` (like an ``nlpsol``); each input is a scalar or an array of the
    input's number of elements (any shape, copied into the buffer), and an input not
    given takes the function's default (``Function.default_in``: 0, or ±inf for an
    ``nlpsol``'s bounds), as in a CasADi call. It returns the outputs as fresh 1-D float64
    arrays: a list in output order, or with keyword inputs a dict by output name.
    :meth:`stats` reads the statistics of the buffer's own memory: the last evaluation's
    return status, success and iteration count for an ``nlpsol``, but its per-function
    call counts and times (``n_call_*``, ``t_proc_*``, ``t_wall_*``) add up over all the
    buffer's evaluations (a CasADi call resets them; the buffer skips that step).

    For a caller that evaluates the same function many times, :attr:`inputs` and
    :attr:`outputs` are the buffer's own arrays: write every input into :attr:`inputs`
    (all of them: an input left alone keeps the previous evaluation's value), call
    :meth:`evaluate`, and read (copy what is kept) :attr:`outputs`; the same numbers as a
    call, without building argument lists and output copies.

    Raises ``RuntimeError`` where the CasADi call raises (the buffer's evaluation turns a
    CasADi exception into one), and ``ValueError`` at construction for a function with a
    sparse input or output.
    """

    def __init__(self, function: ca.Function) -> None:
        if not isinstance(function, ca.Function):
            raise ValueError(f"function must be a casadi.Function, got {type(function).__name__}")
        for kind, count, sparsity in (
            ("input", function.n_in(), function.sparsity_in),
            ("output", function.n_out(), function.sparsity_out),
        ):
            for i in range(count):
                if not sparsity(i).is_dense():
                    raise ValueError(
                        f"{function.name()}'s {kind} {i} must be dense for a NumericFunction"
                    )
        self.function = function
        self.names_in: tuple[str, ...] = tuple(function.name_in())
        self.names_out: tuple[str, ...] = tuple(function.name_out())
        self._index_in = {name: i for i, name in enumerate(self.names_in)}
        self._defaults = tuple(float(function.default_in(i)) for i in range(function.n_in()))
        self._in = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._out = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._buffer, self._eval = function.buffer()
        for i, array in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self._out):
            self._buffer.set_res(i, memoryview(array))
        self.inputs: tuple[np.ndarray, ...] = tuple(self._in)
        """The buffer's input arrays (1-D float64, in input order), for :meth:`evaluate`."""
        self.outputs: tuple[np.ndarray, ...] = tuple(self._out)
        """The buffer's output arrays (1-D float64, in output order), which every
        evaluation overwrites."""

    def evaluate(self) -> None:
        """Evaluate on the values now in :attr:`inputs`, into :attr:`outputs`."""
        self._eval()

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """Evaluate; positional inputs give a list of outputs, keyword ones a dict."""
        inputs = self._in
        if kwargs:
            if args:
                raise ValueError("give the inputs either all by position or all by name")
            unknown = kwargs.keys() - self._index_in.keys()
            if unknown:
                raise ValueError(
                    f"unknown inputs {sorted(unknown)} of {self.function.name()}; "
                    f"allowed: {list(self.names_in)}"
                )
            for name, array, default in zip(self.names_in, inputs, self._defaults, strict=True):
                array[...] = as_input(kwargs.get(name, default))
        else:
            if len(args) != len(inputs):
                raise ValueError(
                    f"{self.function.name()} takes {len(inputs)} inputs, got {len(args)}"
                )
            for array, value in zip(inputs, args, strict=True):
                array[...] = as_input(value)
        self._eval()
        outputs = [array.copy() for array in self._out]
        return dict(zip(self.names_out, outputs, strict=True)) if kwargs else outputs

    def stats(self) -> dict[str, Any]:
        """The statistics of the last evaluation (``Function.stats`` of the buffer's
        memory); raises what CasADi raises when there are none to read."""
        return self._buffer.stats()

    def __deepcopy__(self, memo: Mapping[int, Any]) -> NumericFunction:
        # A FunctionBuffer cannot be copied; a copy gets its own buffer and memory.
        return NumericFunction(self.function)

    def __getstate__(self) -> dict[str, Any]:
        return {"function": self.function}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["function"])  # type: ignore[misc]


def as_input(value: Any) -> Any:
    """``value`` as something numpy assigns to a 1-D input array: a scalar as it is, a DM
    flattened column-major (as CasADi stores it), an array flattened row-major."""
    if isinstance(value, (float, int)):
        return value
    if isinstance(value, ca.DM):
        return value.full().ravel(order="F")
    flat = np.asarray(value, dtype=np.float64)
    return flat if flat.ndim <= 1 else flat.ravel()
