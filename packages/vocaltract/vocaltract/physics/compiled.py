"""One compiled object for a named tuple of arrays and numbers: a numba structref.

A compiled function that takes a named tuple re-types every field on every call from
Python: for the 57 fields :class:`~vocaltract.physics.kernel.Kernel` had, that dispatch cost
4.4-7.8 us per call (2026-12-21, beside the structref's 0.7-1.0 us in the same process),
about half a residual evaluation's arithmetic on the paper's mesh. A
structref is one reference-counted pointer: numba types it from its ``_numba_type_`` and
unboxes one pointer, whatever its number of fields (`vocaltract bench sim --profile` prints
the cost). Compiled code reads its fields by name exactly as it read the named tuple's, and
the fields are the same arrays (no copy), so an array changed in place is seen on both sides.

:func:`compiled` makes the object from a named tuple; Python reads its fields as plain
attributes too (the same objects), can ``_replace`` fields (a new object) and pickle it (it
is rebuilt from the named tuple where it is unpickled).
"""

from __future__ import annotations

from numba import njit, typeof, types
from numba.core.extending import intrinsic
from numba.core.typing import signature
from numba.experimental import structref


@structref.register
class RecordType(types.StructRef):
    """The numba type of a :class:`Record`: one field per field of its named tuple."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Record(structref.StructRefProxy):
    """A named tuple's fields in one compiled object (see the module docstring)."""

    def __iter__(self):
        return iter(self._view)

    def __reduce__(self):
        return compiled, (self._view,)

    def _replace(self, **fields) -> "Record":
        """A new object with ``fields`` replaced (the others are the same arrays)."""
        return compiled(self._view._replace(**fields))

    @property
    def view(self):
        """The named tuple of the fields."""
        return self._view


structref.define_boxing(RecordType, Record)


@intrinsic
def _fill(typingctx, record, values):
    """Set every field of ``record`` from the named tuple ``values`` (same field names)."""
    def codegen(context, builder, sig, args):
        rec, tup = args
        for i, (name, typ) in enumerate(zip(values.fields, values.types)):
            setter = context.get_setattr(name, signature(types.void, record, typ))
            setter(builder, (rec, builder.extract_value(tup, i)))
        return context.get_dummy_value()
    return signature(types.void, record, values), codegen


@njit(cache=True)
def _new(record_type, values):
    record = structref.new(record_type)
    _fill(record, values)
    return record


def compiled(values) -> Record:
    """The :class:`Record` of a named tuple ``values`` of arrays and numbers (its fields
    shared, not copied)."""
    record_type = RecordType([(name, typeof(v)) for name, v in zip(values._fields, values)])
    record = _new(record_type, values)
    record._view = values
    record.__dict__.update(values._asdict())       # Python reads the fields as attributes
    return record
