"""A griffe extension for the API pages: show the fields of `equinox.Module`s as
equinox's own documentation does, `name: type = default`, without the
`eqx.field(static=True, converter=...)` that declares them."""

from __future__ import annotations

import ast

import griffe


class EquinoxFields(griffe.Extension):
    """Replace a class attribute's value `eqx.field(...)` by its default (or
    `factory()`), or by nothing where it has none."""

    def on_attribute_instance(self, *, attr, **kwargs) -> None:
        if attr.value is None:
            return
        text = str(attr.value)
        if not text.startswith(("eqx.field(", "equinox.field(")):
            return
        try:
            call = ast.parse(text, mode="eval").body
        except SyntaxError:
            return
        if not isinstance(call, ast.Call):
            return
        keywords = {k.arg: k.value for k in call.keywords}
        if "default" in keywords:
            attr.value = ast.unparse(keywords["default"])
        elif "default_factory" in keywords:
            attr.value = ast.unparse(keywords["default_factory"]) + "()"
        else:
            attr.value = None
