"""Config errors about several fields at once (a model-level validator's), named as the reader names them.

A message such as "batch_size 99999 is larger than one update (n_steps x n_envs = ...)" names
fields; the CLI sets them with flags (``--batch-size``, ``--n-steps``, ``--n-envs``). A
:class:`FieldsError` keeps its message as a template whose placeholders are the field names, so
``str(error)`` names the fields and :meth:`FieldsError.render` names them any other way::

    raise FieldsError("{batch_size} {size} is larger than one update", size=self.batch_size)

    str(err)                                  # 'batch_size 99999 is larger than one update'
    err.render(lambda f: "--" + f.replace("_", "-"))  # '--batch-size 99999 is larger than one update'

Raised inside a pydantic validator it is a ``value_error`` with no field ``loc``; pydantic keeps
the exception itself in the error's ``ctx["error"]``. A leaf module: it imports nothing of ours.
"""

from __future__ import annotations

import string
from collections.abc import Callable
from functools import partial
from typing import Any


class FieldsError(ValueError):
    """A config error naming fields: ``template``'s placeholders are field names, but those given
    as keyword ``values`` (the numbers, names... the message shows)."""

    def __init__(self, template: str, **values: Any) -> None:
        self.template = template
        self.values = values
        placeholders = (name for _, name, _, _ in string.Formatter().parse(template) if name)
        #: The fields the message names, in the order it names them.
        self.fields: tuple[str, ...] = tuple(dict.fromkeys(p for p in placeholders if p not in values))
        super().__init__(self.render(str))

    def render(self, name_of: Callable[[str], str]) -> str:
        """The message with each field named ``name_of(field)``."""
        return self.template.format(**self.values, **{f: name_of(f) for f in self.fields})

    def __reduce__(self) -> tuple[Any, ...]:  # pickled (e.g. across processes) with its fields
        return (partial(type(self), self.template, **self.values), ())
