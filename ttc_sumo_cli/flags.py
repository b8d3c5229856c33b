"""Flags from config fields: a field's flag has the field's default, type, choices and help.

:meth:`FieldFlags.add` makes the option of one field of a pydantic model
(:class:`~ttc_sumo.envs.config.EnvConfig`, :class:`~agents.train_config.TrainConfig`): its
name is ``--`` + the field's name with ``_`` as ``-`` (or the field's own
``json_schema_extra={"flag": ...}``), its default the field's (or a base config's, such as a
model's saved one), its type the field's annotation, its choices a ``Literal``'s values or a
registry's names, its help the field's ``description`` (a registry's: each entry's). The
:class:`FieldFlags` of a parser remembers which flag it made for which field, to read the
values back (:meth:`FieldFlags.values`) and to name flags, not fields, in a config's
errors (:meth:`FieldFlags.speak`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from ttc_sumo.config_errors import FieldsError
from ttc_sumo.registry import Registry

#: The key of a field's ``json_schema_extra`` that names its flag where it is not the field's name.
FLAG_KEY = "flag"
_FROM_FIELD: Any = object()  # add(default=...) not given: the field's (or the base's) value


def flag_name(model: type[BaseModel], name: str) -> str:
    """The flag of ``model``'s field ``name``: its own ``flag`` or ``--`` + the name, ``_`` as ``-``."""
    extra = model.model_fields[name].json_schema_extra
    if isinstance(extra, dict) and isinstance(extra.get(FLAG_KEY), str):
        return str(extra[FLAG_KEY])
    return "--" + name.replace("_", "-")


def _sequence_of(annotation: Any) -> type | None:
    """The item type of ``tuple[float, ...]`` (or ``tuple[float, ...] | None``), else None."""
    for arg in (annotation, *get_args(annotation)):
        if get_origin(arg) is tuple:
            item = get_args(arg)[0]
            return item if item in (int, float, str) else float  # a constrained float (PositiveFloat)
    return None


def _type_and_choices(model: type[BaseModel], name: str) -> tuple[Callable[[str], Any], tuple[Any, ...] | None]:
    annotation = model.model_fields[name].annotation
    if get_origin(annotation) is Literal:
        values = get_args(annotation)
        return type(values[0]), values
    if annotation in (int, float, str):
        return annotation, None  # type: ignore[return-value]
    if _sequence_of(annotation) is not None:
        return _sequence_of(annotation), None  # type: ignore[return-value]
    raise TypeError(f"{model.__name__}.{name}: no flag for a field of type {annotation}")


def registry_help(registry: Registry[Any]) -> str:
    """``name: description; ...`` of every entry of ``registry`` (plugins' included)."""
    return "; ".join(f"{name}: {entry.description}" for name, entry in registry.items())


class FieldFlags:
    """The flags of config fields one parser has (``parser.set_defaults(flags=...)`` hands
    them to the command and to the error handler)."""

    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parser = parser
        self._dest: dict[tuple[type[BaseModel], str], str] = {}
        self._flag: dict[str, str] = {}

    def add(
        self,
        model: type[BaseModel],
        name: str,
        *,
        base: BaseModel | None = None,
        default: Any = _FROM_FIELD,
        default_text: str | None = None,
        choices_from: Registry[Any] | None = None,
        help: str | None = None,
        **kwargs: Any,
    ) -> argparse.Action:
        """The option of ``model``'s field ``name``.

        Args:
            base: a config whose value of the field is the default (else the field's default).
            default: the option's default instead (None: "not given", the command decides;
                ``default_text`` then says what it does in the help).
            choices_from: a registry whose names are the choices and whose entries' descriptions
                are the help.
            help: the help instead of the field's description.
            kwargs: more of ``add_argument`` (``type`` instead of the field's, ``metavar``...).
        """
        info = model.model_fields[name]
        kind, choices = _type_and_choices(model, name)
        if choices_from is not None:
            choices = choices_from.names()
        if default is _FROM_FIELD:
            default = getattr(base, name) if base is not None else info.get_default(call_default_factory=True)
        text = help or (registry_help(choices_from) if choices_from is not None else info.description) or ""
        if default is None and default_text:
            text = f"{text} (default: {default_text})".lstrip()
        kwargs.setdefault("type", kind)
        if _sequence_of(info.annotation) is not None:
            kwargs.setdefault("nargs", "+")
        action = self.parser.add_argument(
            flag_name(model, name), choices=choices, default=default, help=text.replace("%", "%%"), **kwargs
        )
        self._dest[model, name] = action.dest
        self._flag[name] = flag_name(model, name)
        return action

    def values(self, args: argparse.Namespace, model: type[BaseModel]) -> dict[str, Any]:
        """The fields of ``model`` these flags set in ``args`` (those not given and without a default left out)."""
        found = {name: getattr(args, dest) for (m, name), dest in self._dest.items() if m is model}
        return {name: value for name, value in found.items() if value is not None}

    def flag_of(self, field: str) -> str:
        """The flag that sets ``field``; the field's name if no flag does."""
        return self._flag.get(field, field)

    def speak(self, exc: ValidationError) -> str:
        """A config's validation error as one line in flags: ``--workers: Input should be ...``."""
        return speak(exc, self._flag)


def speak(exc: ValidationError, flags: Mapping[str, str] | None = None) -> str:
    """``exc`` as one line, each field named by its flag in ``flags`` (field -> flag; a field
    without one, or no ``flags``, by its name): ``loc: message; ...``."""
    return "; ".join(_one(err, flags or {}) for err in exc.errors())


def _one(err: ErrorDetails, flags: Mapping[str, str]) -> str:
    cause = err.get("ctx", {}).get("error")
    if isinstance(cause, FieldsError):
        message = cause.render(lambda field: flags.get(field, field))
    elif isinstance(cause, Exception):
        message = str(cause)
    else:
        message = "unknown field" if err["type"] == "extra_forbidden" else err["msg"]
    where = [str(part) for part in err["loc"]]
    if where and where[-1] in flags:
        return f"{flags[where[-1]]}: {message}"
    return f"{'.'.join(where)}: {message}" if where else message
