"""Reading TOML tables of a machine profile, with errors that name the file, table and field.

A leaf module: :mod:`devices.profiles` reads the profile with it and :mod:`devices.arm` reads
its ``[arm]`` table, so neither imports the other's parser.
"""

from __future__ import annotations

import math

from engine.errors import InputError

__all__ = ["ProfileError", "TableReader"]


class ProfileError(InputError):
    """A machine profile that is missing, unreadable or has a bad field."""


class TableReader:
    """Typed access to a TOML table that names the file and table in every error."""

    def __init__(self, data: dict, where: str, table: str = ""):
        self.data = data
        self.where = where
        self.table = table
        self.read: set[str] = set()  # the keys asked for, so the rest can be refused

    def refuse_unread(self, also_known: frozenset[str] = frozenset()) -> None:
        """Refuse a key of this table that nothing asked for (a typo such as ``drow``, or a
        field this kind of profile does not use), which would otherwise be silently ignored."""
        for key in self.data:
            if key not in self.read and key not in also_known:
                raise ProfileError(
                    f"{self.field_name(key)}: unknown field, or one this profile does not use"
                )

    def field_name(self, key: str) -> str:
        """``key`` named with its file and table, as every error message names it."""
        return f"{self.where}: [{self.table}] {key}" if self.table else f"{self.where}: {key}"

    def sub(self, key: str, required: bool = True) -> TableReader | None:
        self.read.add(key)
        value = self.data.get(key)
        if value is None:
            if required:
                raise ProfileError(f"{self.where}: missing table [{key}]")
            return None
        if not isinstance(value, dict):
            raise ProfileError(f"{self.where}: {key} must be a table")
        return TableReader(value, self.where, key)

    def get(self, key: str, kind, default=..., choices=None, positive=False, minimum=None):
        self.read.add(key)
        if key not in self.data:
            if default is ...:
                raise ProfileError(f"{self.field_name(key)} is missing")
            return default
        value = self.data[key]
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ProfileError(f"{self.field_name(key)} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ProfileError(f"{self.field_name(key)} must be a finite number, got {value!r}")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ProfileError(f"{self.field_name(key)} must be an integer, got {value!r}")
        elif not isinstance(value, kind):
            raise ProfileError(f"{self.field_name(key)} must be a {kind.__name__}, got {value!r}")
        if choices is not None and value not in choices:
            raise ProfileError(
                f"{self.field_name(key)} must be one of {', '.join(choices)}, got {value!r}"
            )
        if positive and not value > 0:
            raise ProfileError(f"{self.field_name(key)} must be a positive number, got {value!r}")
        if minimum is not None and value < minimum:
            raise ProfileError(f"{self.field_name(key)} must be at least {minimum}, got {value!r}")
        return value

    def numbers(self, key: str) -> tuple[float, ...]:
        self.read.add(key)
        value = self.data.get(key)
        if not isinstance(value, list) or not value:
            raise ProfileError(f"{self.field_name(key)} must be a non-empty list of numbers")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProfileError(
                    f"{self.field_name(key)} must hold finite numbers only, got {v!r}"
                )
        return tuple(float(v) for v in value)
