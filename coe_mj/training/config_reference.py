"""The configuration reference page (``docs/reference/config.md``, written by ``coe-mj site``): every field
of :class:`coe_mj.training.config.TrainConfig` and of its groups (:mod:`coe_mj.training.components`), with
its default and its docstring, read from the source so that the page and the code cannot disagree."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re

from coe_mj.training.config import GROUPS, TrainConfig

#: reST roles and literals as Markdown
_ROLE = re.compile(r":(?:mod|class|func|meth|attr|data):`~?([^`]+)`")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of the dataclass ``cls``, by field name."""
    body = ast.parse(inspect.getsource(cls)).body[0].body  # type: ignore[attr-defined]
    out: dict[str, str] = {}
    for node, after in zip(body, body[1:], strict=False):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            out[node.target.id] = inspect.cleandoc(after.value.value)
    return out


def markdown_text(text: str) -> str:
    """A docstring as Markdown: ``code`` and reST roles as `code`, its lines joined."""
    text = _ROLE.sub(lambda m: f"`{m.group(1)}`", text).replace("``", "`")
    return " ".join(line.strip() for line in text.splitlines())


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        return f"`{f.default}`"
    return "empty" if f.default_factory is not dataclasses.MISSING else "—"  # type: ignore[misc]


def _section(cls: type, skip: tuple[str, ...] = ()) -> list[str]:
    docs = field_docs(cls)
    out: list[str] = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        out += [f"`{f.name}` (default {_default(f)})", f": {markdown_text(docs.get(f.name, ''))}", ""]
    return out


def markdown(generated: str) -> str:
    """The page: the protocol's fields, then each group's; ``generated``: the page's generated-by note."""
    lines = ["# Configuration reference", "", generated, "",
             "Every field of a training run, with its default and what it means, read from "
             "`coe_mj/training/config.py` and `coe_mj/training/components.py`. A field is named the same "
             "way everywhere a person or a file names it: `--set NAME=VALUE` on `coe-mj train`, `sweep` and "
             "`compare`, the keys of a run's `config.json`. In code it is `cfg.NAME` for the protocol's "
             "fields and `cfg.GROUP.NAME` for a group's. The presets (`smoke`, `fast`, `paper`) and the env "
             "families set some of them first (`coe_mj.training.config.preset_config`).", "",
             "## The protocol (`cfg.NAME`)", ""]
    lines += _section(TrainConfig, skip=tuple(GROUPS))
    for name, cls in GROUPS.items():
        doc = markdown_text(inspect.cleandoc(cls.__doc__ or ""))
        lines += [f"## `{name}`: {cls.__name__} (`cfg.{name}.NAME`)", "", doc, ""]
        lines += _section(cls)
    return "\n".join(lines).rstrip() + "\n"
