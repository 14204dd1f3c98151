"""The MCTS variants as rulesim defines them: read from `rulesim variants --json` (the bundled
`scenarios/mcts/variants.toml` and the `--variants` files), never restated here.

    from rulesim_client.variants import resolve_variant

    r = resolve_variant("sa-lex-keep", variants=["keep-lane-variants.toml"],
                        rules="keep-lane-rules.toml")
    [e.name for e in r.variant.elements]   # ['collision', 'keep_lane', 'base']

The `rulesim` binary checks what `rulesim run` checks before a planner starts: each file's
format (refusals name file:line:col), clashing names, the name asked for (an unknown one gets
the list of known ones), and that the variant and every added one name only rules of the rule
set. A refusal is a `VariantError` with the binary's message.
"""

import json
import os
import subprocess
from dataclasses import dataclass
from typing import Any, Optional, Sequence, Tuple, Union

from .server import find_binary

PathLike = Union[str, "os.PathLike[str]"]

#: the element kinds this client computes (`rulesim variants --json`, "kind")
KINDS = ("collision+base", "collision", "rule", "base")


class VariantError(ValueError):
    """`rulesim variants` refused: the message is its error."""


@dataclass(frozen=True)
class Element:
    """One reward element: its name as the variants file writes it, its kind (one of
    `KINDS`: "collision" r_col, "base" r_base, "collision+base" SA's scalar, "rule" the
    penalties of the rule `name`), and its TLO threshold if the file gives one (None: the MCTS
    config's)."""

    name: str
    kind: str
    threshold: Optional[float]


@dataclass(frozen=True)
class Variant:
    """A variant: what `--variant` names, what reports print, its elements in priority order,
    the file that defines it, and whether that is the bundled one."""

    name: str
    label: str
    elements: Tuple[Element, ...]
    file: str
    bundled: bool


@dataclass(frozen=True)
class Rule:
    """A rule of the rule set: its name, its weight (the penalty per violation) and priority."""

    name: str
    weight: float
    priority: Optional[int]


@dataclass(frozen=True)
class Resolved:
    """A variant checked against a rule set (`rule_set` None: no rules; `rules` in the rule
    set's order, which is the order of the snapshot's violation counts)."""

    variant: Variant
    rule_set: Optional[str]
    rules: Tuple[Rule, ...]


def _variant(v: Any) -> Variant:
    elements = tuple(
        Element(str(e["name"]), str(e["kind"]), None if e["threshold"] is None else float(e["threshold"]))
        for e in v["elements"]
    )
    for e in elements:
        if e.kind not in KINDS:
            raise VariantError(
                f"variant '{v['name']}': element '{e.name}' is of kind '{e.kind}', which this "
                f"rulesim_client does not know ({', '.join(KINDS)}): use the client of the "
                "rulesim binary's version"
            )
    return Variant(str(v["name"]), str(v["label"]), elements, str(v["file"]), bool(v["bundled"]))


def resolve_variant(
    name: Optional[str],
    *,
    variants: Sequence[PathLike] = (),
    rules: Optional[PathLike] = None,
    no_rules: bool = False,
    binary: Optional[str] = None,
    timeout_s: float = 60.0,
) -> Resolved:
    """The variant `name` (None: the default variant, the one rulesim's MCTS planner runs when
    none is named, as `rulesim variants --default` says) of the bundled ones and those of the
    files `variants`, checked against the rule set `rules` (a rule set file; None: the bundled
    merge rules; `no_rules`: none), by `rulesim variants` (`binary`, else what
    `server.find_binary` finds: $RULESIM_BIN, the one installed with the package, `rulesim` on
    the PATH)."""
    which = ["--default"] if name is None else ["--variant", name]
    args = [find_binary(binary), "variants", *which, "--json"]
    for f in variants:
        args += ["--variants", os.fspath(f)]
    if no_rules:
        args.append("--no-rules")
    elif rules is not None:
        args += ["--rules", os.fspath(rules)]
    try:
        out = subprocess.run(
            args, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL
        )
    except subprocess.TimeoutExpired as e:
        raise VariantError(f"{' '.join(args)} did not answer within {timeout_s:.0f} s") from e
    if out.returncode != 0:
        msg = out.stderr.strip()
        raise VariantError(msg[len("error: "):] if msg.startswith("error: ") else msg)
    got = json.loads(out.stdout)
    rule_set = got["rule_set"]
    rules_of = tuple(
        Rule(str(r["name"]), float(r["weight"]), r["priority"])
        for r in (rule_set["rules"] if rule_set else [])
    )
    (v,) = got["variants"]
    return Resolved(_variant(v), rule_set["name"] if rule_set else None, rules_of)
