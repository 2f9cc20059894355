"""A config's fields as `lwail methods --show` lists them: the dotted name, the type, the value,
and the first sentence of the field's docstring (the string literal right after the field in its
class body, read from the class's source)."""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import itertools
import textwrap
import typing
from typing import Any


@dataclasses.dataclass(frozen=True)
class FieldDoc:
    key: str
    """Dotted for a field of a nested config (td3.actor_lr)."""
    type: str
    value: Any
    doc: str
    """The first sentence of the field's docstring; '' when it has none."""


def describe(config: Any, prefix: str = "") -> list[FieldDoc]:
    """Every field of the dataclass `config` in declaration order, those of nested configs in
    their place, dotted, with `config`'s values."""
    hints = typing.get_type_hints(type(config))
    docs = field_docstrings(type(config))
    rows: list[FieldDoc] = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            rows += describe(value, f"{prefix}{f.name}.")
        else:
            doc = docs.get(f.name, "")
            first = first_sentence(doc)
            rows.append(FieldDoc(prefix + f.name, type_name(hints[f.name]), value, first))
    return rows


ABBREVIATIONS = ("Eq.", "e.g.", "i.e.", "Fig.", "vs.", "al.")
"""Periods that end no sentence in our docstrings."""


def first_sentence(doc: str) -> str:
    """A docstring's first sentence, its lines joined ('' for none): lines break mid-sentence."""
    words = doc.split()
    for i, word in enumerate(words):
        if word.endswith(".") and not word.endswith(ABBREVIATIONS):
            return " ".join(words[: i + 1])
    return " ".join(words)


def type_name(hint: Any) -> str:
    """int, str | None, tuple[int, ...], Literal['concat', 'difference']."""
    return hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")


def field_docstrings(cls: type) -> dict[str, str]:
    """{field name: docstring} of the fields `cls` and its dataclass bases declare; a field
    redeclared in a subclass takes the subclass's."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs |= declared_docstrings(klass)
    return docs


@functools.cache
def declared_docstrings(klass: type) -> dict[str, str]:
    """{field name: docstring} of the annotated fields in `klass`'s own body."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
    body = next(node for node in tree.body if isinstance(node, ast.ClassDef)).body
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs
