"""Named fields of a float array: every address computed from a declaration.

Every float array a compiled kernel reads or writes (a controller's ``io`` and ``cp``, a
plant's own states, parameters and scratch) is laid out by a :class:`Layout`, as MuJoCo's
``mjmodel.h`` lays out its model: each field names its owner, its shape and what it holds,
and every address is computed from the fields before it, never written by hand.  Kernels
read the addresses as module constants (``P_K = LAYOUT["k"]``), which numba compiles in,
so a named layout costs nothing at run time.

It sits in the model layer so that the plants (:mod:`jibsway.model.plants`) and the
controllers (:mod:`jibsway.controllers.layout`, which adds the parameter vector and the
``io`` array) declare their arrays with the one class.
"""

from __future__ import annotations

import math

Shape = int | tuple[int, ...]
Field = tuple[str, Shape] | tuple[str, Shape, str]
"""``(name, shape)`` or ``(name, shape, doc)``; a shape ``n`` is ``(n,)``, stored flat,
row-major."""


def _shape(shape: Shape) -> tuple[int, ...]:
    return (shape,) if isinstance(shape, int) else tuple(shape)


class Layout:
    """The named fields of one region of a float array, in order, from address ``start``.

    ``layout[name]`` is the address of field ``name`` in the whole array; ``size`` the
    region's length and ``end`` the address after it.  ``owner`` names the region in
    :meth:`table` and in errors.
    """

    def __init__(self, owner: str, *fields: Field, start: int = 0) -> None:
        self.owner = owner
        self.start = start
        self.fields = fields
        self.offsets: dict[str, int] = {}
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.docs: dict[str, str] = {}
        address = start
        for spec in fields:
            name, shape = spec[0], _shape(spec[1])
            size = math.prod(shape)
            if name in self.offsets or size < 1 or min(shape) < 1:
                raise ValueError(f"{owner}: field {name!r} repeated or empty")
            self.offsets[name] = address
            self.shapes[name] = shape
            self.docs[name] = spec[2] if len(spec) > 2 else ""
            address += size
        self.size = address - start
        self.end = address

    def __getitem__(self, name: str) -> int:
        """Address of field ``name``."""
        return self.offsets[name]

    def __contains__(self, name: object) -> bool:
        return name in self.offsets

    def sizes(self) -> dict[str, int]:
        """Number of floats per field."""
        return {name: math.prod(shape) for name, shape in self.shapes.items()}

    def slot(self, name: str) -> slice:
        """The slice of field ``name`` in the whole array."""
        start = self.offsets[name]
        return slice(start, start + math.prod(self.shapes[name]))

    def shifted(self, owner: str, start: int) -> Layout:
        """The same fields from address ``start`` (a state's derivative, a block's copy)."""
        return Layout(owner, *self.fields, start=start)

    def table(self) -> list[tuple[str, int, tuple[int, ...], str]]:
        """``(owner.field, address, shape, doc)`` per field, for documentation and tests."""
        return [
            (f"{self.owner}.{name}", self.offsets[name], self.shapes[name], self.docs[name])
            for name in self.offsets
        ]
