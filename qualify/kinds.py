"""The registry of compiled kinds: what each kind number of a family stands for.

A *family* is a part of the time loop that comes in interchangeable kinds:
the loading motor's torque controllers and the loading motor's friction
models today. A *kind* of a family is

- a number, unique in its family, and a name (the controller's YAML ``type``,
  the friction ``model``), unique too;
- a parameter *record*: a :class:`typing.NamedTuple` of floats, ints, bools,
  nested records and fixed tuples of records, which numba passes by value
  (every field a register or a stack slot, no array, no index layout);
- a compiled *step* function that reads the record;
- the *slot* it occupies in its family's compiled bundle (the NamedTuple the
  kernel's built-in dispatch switches on, one slot per record type), or
  ``None`` for a plug-in kind, which the kernel is compiled for separately
  (see ``docs/extending.md``).

Registering checks, with a message that says which kind and what to do:
numbers and names unique, the record's fields of a type numba passes by value,
the step compiled, and a slot present in the bundle with that record type.
:func:`make_record` builds a record with every field converted to its
declared type (so that numba sees the same types every run and never
recompiles) and rejects a wrong number of values or a non-finite one.
"""

from __future__ import annotations

import functools
import math
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class KindError(TypeError):
    """A kind registered inconsistently (raised when its module is imported)."""


_SCALARS = (float, int, bool)


def is_record_type(record: Any) -> bool:
    """Whether ``record`` is a NamedTuple class."""
    return isinstance(record, type) and issubclass(record, tuple) and hasattr(record, "_fields")


@functools.cache
def record_fields(record: type) -> dict[str, Any]:
    """The record's fields and their declared types (annotations resolved once a class);
    do not modify the dict returned."""
    hints = typing.get_type_hints(record)
    return {name: hints[name] for name in record._fields}


def check_record(record: Any, where: str) -> None:
    """Raise :class:`KindError` unless ``record`` is a NamedTuple numba can pass by value."""
    if not is_record_type(record):
        raise KindError(
            f"{where}: the parameter record must be a typing.NamedTuple class, got {record!r}"
        )
    try:
        fields = record_fields(record)
    except Exception as exc:  # an annotation that does not resolve
        raise KindError(
            f"{where}: cannot resolve the field types of {record.__name__}: {exc}"
        ) from None
    for name, annotation in fields.items():
        _check_field(annotation, f"{where}: {record.__name__}.{name}")


def _check_field(annotation: Any, where: str) -> None:
    if annotation in _SCALARS:
        return
    if is_record_type(annotation):
        check_record(annotation, where)
        return
    if typing.get_origin(annotation) is tuple:
        members = typing.get_args(annotation)
        if members and Ellipsis not in members and len(set(members)) == 1:
            _check_field(members[0], where)
            return
    raise KindError(
        f"{where}: field type {annotation!r} is not float, int, bool, a record or a fixed "
        "tuple of one record type (arrays and variable lengths belong in the state)"
    )


def _convert(annotation: Any, value: Any, where: str) -> Any:
    if annotation is bool:
        return bool(value)
    if annotation is int:
        if isinstance(value, float) and not value.is_integer():
            raise KindError(f"{where}: expected a whole number, got {value!r}")
        return int(value)
    if annotation is float:
        number = float(value)
        if not math.isfinite(number):
            raise KindError(f"{where}: expected a finite number, got {value!r}")
        return number
    if is_record_type(annotation):
        if not isinstance(value, annotation):
            raise KindError(f"{where}: expected a {annotation.__name__}, got {value!r}")
        return value
    member = typing.get_args(annotation)[0]
    values = tuple(value)
    if len(values) != len(typing.get_args(annotation)):
        raise KindError(
            f"{where}: expected {len(typing.get_args(annotation))} {member.__name__}, "
            f"got {len(values)}"
        )
    return tuple(_convert(member, v, where) for v in values)


def make_record(record: type, *values: Any, **named: Any) -> Any:
    """An instance of ``record`` with each field converted to its declared type.

    Raises :class:`KindError` on a wrong number of values, an unknown or missing
    field, a non-finite float or a fractional int.
    """
    fields = record_fields(record)
    if values and named:
        raise KindError(f"{record.__name__}: give the fields by position or by name, not both")
    if values:
        if len(values) != len(fields):
            raise KindError(
                f"{record.__name__}: expected {len(fields)} values ({', '.join(fields)}), "
                f"got {len(values)}"
            )
        named = dict(zip(fields, values, strict=True))
    unknown = sorted(set(named) - set(fields))
    missing = [name for name in fields if name not in named]
    if unknown or missing:
        raise KindError(
            f"{record.__name__}: "
            + "; ".join(
                part
                for part in (
                    f"unknown fields {unknown}" if unknown else "",
                    f"missing fields {missing}" if missing else "",
                )
                if part
            )
        )
    return record(*(_convert(t, named[n], f"{record.__name__}.{n}") for n, t in fields.items()))


def zero_record(record: type) -> Any:
    """The record with every field zero (false): the filler of unused bundle slots."""
    values = []
    for annotation in record_fields(record).values():
        if annotation in _SCALARS:
            values.append(annotation(0))
        elif is_record_type(annotation):
            values.append(zero_record(annotation))
        else:
            members = typing.get_args(annotation)
            values.append(tuple(zero_record(m) if is_record_type(m) else m(0) for m in members))
    return record(*values)


@dataclass(frozen=True)
class Kind:
    """One registered kind of a family."""

    family: str
    number: int
    name: str
    record: type
    step: Callable
    slot: str | None  # field of the family's bundle, or None: a plug-in
    owner: str  # who registered it (module.qualname), for messages


class Family:
    """The kinds of one part of the time loop, and the compiled bundle of the built-in ones.

    ``edit_here`` names the module holding the bundle and its dispatch: the
    one place to edit to make a kind built-in.
    """

    def __init__(self, name: str, edit_here: str) -> None:
        self.name = name
        self.edit_here = edit_here
        self._by_number: dict[int, Kind] = {}
        self._by_name: dict[str, Kind] = {}
        self._bundle: type | None = None
        self._fillers: dict[str, Any] = {}

    def register(
        self,
        number: int,
        name: str,
        record: type,
        step: Callable,
        slot: str | None = None,
        owner: str = "",
        example: Callable[[], Any] | None = None,
    ) -> Kind:
        """Add a kind; raises :class:`KindError` if it clashes or its parts do not fit.

        ``example`` builds a record the way a run will (the kind's defaults):
        it must be a ``record``, so a record built with the wrong fields fails
        here, at import, rather than in a run.
        """
        where = f"{self.name} kind {name!r} ({owner or 'unnamed'})"
        if isinstance(number, bool) or not isinstance(number, int) or number < 0:
            raise KindError(f"{where}: the kind number must be an int >= 0, got {number!r}")
        if number in self._by_number:
            taken = self._by_number[number]
            raise KindError(
                f"{where}: {self.name} kind number {number} is already taken by "
                f"{taken.name!r} ({taken.owner}); choose a number not in {sorted(self._by_number)}"
            )
        if name in self._by_name:
            taken = self._by_name[name]
            raise KindError(
                f"{where}: the name {name!r} is already taken by {self.name} kind "
                f"{taken.number} ({taken.owner})"
            )
        check_record(record, where)
        if not hasattr(step, "py_func"):
            raise KindError(f"{where}: the step function must be compiled (qualify.jit.jit)")
        if slot is not None:
            self._check_slot(slot, record, where)
        elif any(k.record is record for k in self.kinds()):
            raise KindError(
                f"{where}: a plug-in's record type names its step, so it must be its own; "
                f"{record.__name__} is already used by another {self.name} kind"
            )
        if example is not None:
            try:
                built = example()
            except NotImplementedError:
                raise KindError(f"{where}: define parameters(), which builds its record") from None
            except KindError as exc:
                raise KindError(f"{where}: its defaults do not build a record: {exc}") from None
            if type(built) is not record:
                raise KindError(
                    f"{where}: its parameters are a {type(built).__name__}, not its record "
                    f"{record.__name__}"
                )
        kind = Kind(self.name, number, name, record, step, slot, owner)
        self._by_number[number] = kind
        self._by_name[name] = kind
        return kind

    def _check_slot(self, slot: str, record: type, where: str) -> None:
        if self._bundle is None:
            return  # checked when the bundle is sealed
        fields = record_fields(self._bundle)
        if slot not in fields:
            raise KindError(
                f"{where}: the compiled bundle {self._bundle.__name__} has no slot {slot!r} "
                f"(its slots: {', '.join(list(fields)[1:])}); add one in {self.edit_here}, "
                "or register it as a plug-in (slot None)"
            )
        if fields[slot] is not record:
            raise KindError(
                f"{where}: slot {slot!r} of {self._bundle.__name__} holds "
                f"{fields[slot].__name__}, not {record.__name__}"
            )

    def register_built_ins(
        self, built_in: tuple[tuple[int, type, Any, str], ...], register: Any, bundle: type
    ) -> None:
        """Register each (number, class, step, slot) of the family's built-in table with
        ``register`` (the family's own register function), checking each class's ``kind``
        against its number, then :meth:`seal` the bundle."""
        for number, cls, step, slot in built_in:
            if cls.__dict__.get("kind") != number:
                raise AssertionError(f"{cls.__name__}.kind is not {number} ({self.edit_here})")
            register(cls, step, slot)
        self.seal(bundle)

    def seal(self, bundle: type) -> None:
        """Declare the compiled bundle; check it against the kinds registered so far.

        The bundle is a NamedTuple whose first field ``kind: int`` selects the
        kind and whose other fields are one record per slot.
        """
        where = f"{self.name} bundle {getattr(bundle, '__name__', bundle)!r} ({self.edit_here})"
        check_record(bundle, where)
        fields = record_fields(bundle)
        if next(iter(fields), None) != "kind" or fields["kind"] is not int:
            raise KindError(f"{where}: its first field must be 'kind: int'")
        self._bundle = bundle
        for kind in self._by_number.values():
            if kind.slot is not None:
                self._check_slot(kind.slot, kind.record, f"{self.name} kind {kind.name!r}")
        used = {kind.slot for kind in self._by_number.values()}
        for slot in list(fields)[1:]:
            if slot not in used:
                raise KindError(f"{where}: slot {slot!r} has no registered kind")
        self._fillers = {slot: zero_record(fields[slot]) for slot in list(fields)[1:]}

    def unregister(self, number: int) -> None:
        """Remove a plug-in kind (a test undoing its registration); built-ins stay."""
        kind = self[number]
        if kind.slot is not None:
            raise KindError(f"{self.name} kind {kind.name!r} is built in; it cannot be removed")
        del self._by_number[number]
        del self._by_name[kind.name]

    def idle_bundle(self, number: int) -> Any:
        """The bundle with kind ``number`` (one no branch takes: the family's part idle)
        and every slot zero."""
        if self._bundle is None:
            raise KindError(f"{self.name}: the bundle is not sealed ({self.edit_here})")
        if number in self._by_number:
            raise KindError(f"{self.name}: kind {number} is registered, it cannot mean idle")
        return self._bundle(kind=number, **self._fillers)

    def __getitem__(self, number: int) -> Kind:
        try:
            return self._by_number[number]
        except KeyError:
            raise KindError(
                f"{self.name} kind {number} is not registered (registered: "
                f"{', '.join(f'{k.number} {k.name}' for k in self.kinds())})"
            ) from None

    def plugin_step(self, record: type) -> Callable | None:
        """The compiled step of the plug-in kind whose record type is ``record``, if any."""
        for kind in self._by_number.values():
            if kind.slot is None and kind.record is record:
                return kind.step
        return None

    @property
    def bundle(self) -> type | None:
        """The compiled bundle of the built-in kinds (None before :meth:`seal`)."""
        return self._bundle

    def kinds(self) -> list[Kind]:
        """The registered kinds, by number."""
        return [self._by_number[n] for n in sorted(self._by_number)]

    def compiled_argument(self, number: int, record: Any) -> Any:
        """What the kernel receives for a kind: the bundle with its slot filled (built-in),
        or the record itself (plug-in)."""
        kind = self[number]
        if not isinstance(record, kind.record):
            raise KindError(
                f"{self.name} kind {kind.name!r}: expected a {kind.record.__name__} record, "
                f"got {type(record).__name__}"
            )
        if kind.slot is None:
            return record
        if self._bundle is None:
            raise KindError(f"{self.name}: the bundle is not sealed ({self.edit_here})")
        return self._bundle(kind=number, **{**self._fillers, kind.slot: record})
