"""Refusing keys a schema does not define (`+profile.cycle=1`), with the closest valid key in the message."""

from __future__ import annotations

import dataclasses
import difflib
import typing


def _schema_of(tp: object) -> tuple[str, type] | None:
    """('one', C) for a dataclass-typed field (optional or not), ('each', C) for dict/list of dataclass C."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if dataclasses.is_dataclass(tp):
        return "one", tp  # type: ignore[return-value]
    origin = typing.get_origin(tp)
    if origin in (dict, list) and args and dataclasses.is_dataclass(args[-1]):
        return "each", args[-1]
    if len(args) == 1 and dataclasses.is_dataclass(args[0]):
        return "one", args[0]
    return None


def refuse_unknown_keys(cfg: object, schema_cls: type, prefix: str = "") -> None:
    """Raise a one-line ValueError for any key of the composed config that `schema_cls` does not define.

    Hydra's `+group.key=value` adds keys even to structured configs, and `OmegaConf.to_object` then sets them as
    plain attributes on the dataclass, so a misspelt key (`+profile.cycle=1`) would be accepted silently."""
    from omegaconf import DictConfig, ListConfig

    if not isinstance(cfg, DictConfig):
        return
    hints = typing.get_type_hints(schema_cls)
    names = [f.name for f in dataclasses.fields(schema_cls)]
    for key in cfg.keys():
        path = f"{prefix}{key}"
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"did you mean {prefix}{close[0]}?" if close else f"keys: {', '.join(names)}"
            where = prefix.rstrip(".") or "the config"
            raise ValueError(f"{path}: {where} has no key {key!r} ({hint})")
        schema = _schema_of(hints[str(key)])
        if schema is None:
            continue
        value = cfg._get_node(key)
        if schema[0] == "one":
            refuse_unknown_keys(value, schema[1], f"{path}.")
        elif isinstance(value, DictConfig):
            for k in value.keys():
                refuse_unknown_keys(value._get_node(k), schema[1], f"{path}.{k}.")
        elif isinstance(value, ListConfig):
            for i, item in enumerate(value):
                refuse_unknown_keys(item, schema[1], f"{path}[{i}].")
