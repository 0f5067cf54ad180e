"""The apps' command line: `seed=0-9` ranges, overrides on both sides of `-m`, and the groups their --help lists."""

from __future__ import annotations

import re
from collections.abc import Sequence

# keys whose `A-B` value is an inclusive integer range (Hydra itself reads `0-9` as the string "0-9")
RANGE_KEYS = ("seed", "network.width", "network.depth", "profile.cycles")
_RANGE = re.compile(r"^(?P<key>[\w.]+)=(?P<a>-?\d+)-(?P<b>\d+)(?::(?P<step>\d+))?$")


def expand_ranges(argv: Sequence[str], keys: Sequence[str] = RANGE_KEYS) -> list[str]:
    """Rewrite `key=A-B` (and `key=A-B:STEP`) into Hydra's `key=range(A,B+1[,STEP])`; other args unchanged."""
    out = []
    for arg in argv:
        m = _RANGE.match(arg)
        if m and m["key"].lstrip("+~") in keys:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise SystemExit(f"selfexp: {arg}: the range end {b} is below its start {a}")
            step = f",{m['step']}" if m["step"] else ""
            out.append(f"{m['key']}=range({a},{b + 1}{step})")
        else:
            out.append(arg)
    return out


def _hydra_flags() -> dict[str, tuple[str, ...] | None]:
    """Hydra's own flags and what follows them: None = nothing, () = any one value, a tuple = one of those
    or nothing (`--info [defaults]`); read from Hydra's parser so a new flag needs no edit here."""
    from hydra._internal.utils import get_args_parser

    flags: dict[str, tuple[str, ...] | None] = {}
    for action in get_args_parser()._actions:
        takes = None if action.nargs == 0 else tuple(action.choices or ()) if action.nargs == "?" else ()
        flags.update(dict.fromkeys(action.option_strings, takes))
    return flags


def overrides_last(argv: Sequence[str]) -> list[str]:
    """Move every override (a token that is neither a flag nor a flag's value) after Hydra's flags.

    Hydra 1.3.8's argparse reads the overrides as one contiguous group, so `a=1 -m b=2` fails with
    "unrecognized arguments: b=2" (fixed upstream after 1.3.8); `argv[0]` stays first.
    """
    known = _hydra_flags()
    flags: list[str] = []
    overrides: list[str] = []
    rest = list(argv[1:])
    i = 0
    while i < len(rest):
        tok = rest[i]
        i += 1
        if not tok.startswith("-"):  # overrides start with a key, `+`, `++` or `~`, never with `-`
            overrides.append(tok)
            continue
        flags.append(tok)
        takes = known.get(tok)  # `--flag=value` is one token: not in `known`, takes nothing more
        if takes is not None and i < len(rest) and (not takes or rest[i] in takes):
            flags.append(rest[i])
            i += 1
    return [*argv[:1], *flags, *overrides]


HELP_GROUPS_RESOLVER = "selfexp.groups"


def group_options(*groups: str) -> str:
    """`group: option, option` per group, as Hydra's own help lists them, without the `*_schema` entries that
    the ConfigStore adds: `${selfexp.groups:robot,curriculum}` in a conf/hydra/help template."""
    from hydra.core.global_hydra import GlobalHydra

    loader = GlobalHydra.instance().config_loader()
    lines = []
    for group in groups:
        options = [o for o in loader.get_group_options(group) if not o.endswith("_schema")]
        lines.append(f"  {group}: {', '.join(sorted(options))}")
    return "\n".join(lines)


def app_argv(argv: Sequence[str]) -> list[str]:
    """The command line each app hands to Hydra: ranges expanded, overrides after the flags; registers the
    resolver its --help template uses."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver(HELP_GROUPS_RESOLVER):
        OmegaConf.register_new_resolver(HELP_GROUPS_RESOLVER, group_options)
    return overrides_last(expand_ranges(argv))
