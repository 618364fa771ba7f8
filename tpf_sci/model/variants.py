"""Names of the integrated model's variants (Table 7.3); its outputs are in `tpf_sci.vocabulary`.

Standard library only, so that the command line validates variant and output names before it
loads the numerical stack. `tpf_sci.model.integrated` re-exports everything here.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from tpf_sci.vocabulary import OUTPUTS
from tpf_sci.wiring import optional_blocks

__all__ = [
    "COMPONENTS",
    "DEFAULT_VARIANT",
    "MODEL_NAMES",
    "OUTPUTS",
    "VariantError",
    "components_of",
    "variant_name",
]

#: Table 7.3 model names, in the table's order.
MODEL_NAMES = (
    "OL", "CL_ACS", "CL_OC", "CL_SN_OC", "CL_ACS_OC", "CL_ACS_SN_OC",
    "OL_ISO", "CL_ISO_ACS", "CL_ISO_OC", "CL_ISO_SN_OC", "CL_ISO_ACS_OC", "CL_ISO_ACS_SN_OC",
)  # fmt: skip
#: Variant the studies analyse by default (``uncertainty``, ``modulus-study``): the full closed
#: loop, Table 7.3's last model.
DEFAULT_VARIANT = MODEL_NAMES[-1]
_TOKENS = optional_blocks()
#: Optional components, in name order (`tpf_sci.wiring.BLOCKS`).
COMPONENTS = tuple(_TOKENS.values())


class VariantError(ValueError):
    """Unknown model variant name."""


def components_of(name: str, extra: Mapping[str, str] | None = None) -> frozenset[str]:
    """Optional components of a variant name (``CL_ISO_ACS_SN_OC`` -> all four).

    Names follow Table 7.3: ``OL`` or ``OL_ISO`` without feedback or optical control, else
    ``CL`` followed by any of ``_ISO``, ``_ACS``, ``_SN``, ``_OC`` in that order; ``extra`` maps
    the tokens of added optional blocks (`tpf_sci.model.sources.OptionalFilter`) to their block
    names, which follow in that order.
    """
    known = {**_TOKENS, **(extra or {})}
    parts = name.split("_")
    head, tokens = parts[0], parts[1:]
    if head not in ("OL", "CL") or any(t not in known for t in tokens):
        raise VariantError(
            f"unknown model variant {name!r}; Table 7.3 names are {MODEL_NAMES}"
            + (f", added tokens {sorted(extra)}" if extra else "")
        )
    components = frozenset(known[t] for t in tokens)
    if variant_name(components, extra) != name:
        raise VariantError(
            f"model variant {name!r} is not in canonical form; did you mean "
            f"{variant_name(components, extra)!r}?"
        )
    return components


def variant_name(components: Iterable[str], extra: Mapping[str, str] | None = None) -> str:
    """Canonical variant name of a set of optional components (``extra`` as in
    `components_of`)."""
    known = {**_TOKENS, **(extra or {})}
    comps = set(components)
    unknown = comps - set(known.values())
    if unknown:
        choices = (*COMPONENTS, *(extra or {}).values())
        raise VariantError(f"unknown components {sorted(unknown)}; choose from {choices}")
    closed = comps & {"acs", "sn", "oc"}
    tokens = [t for t, c in known.items() if c in comps]
    return "_".join(["CL" if closed else "OL", *tokens])
