"""Render the case-file reference (docs/case_reference.md) from the JSON schemas the loader validates with,
so the documentation cannot drift from what is accepted.   python tools/case_reference.py > docs/case_reference.md"""
from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from coupler import registry, schema  # noqa: E402
from coupler.case import solver_schema  # noqa: E402


def type_of(s: dict) -> str:
    if "enum" in s:
        return " \\| ".join(f"`{v}`" for v in s["enum"])
    if "const" in s:
        return f"`{s['const']}`"
    for key in ("oneOf", "anyOf"):
        if key in s and all(isinstance(x, dict) for x in s[key]) and "type" not in s:
            return " or ".join(type_of(x) for x in s[key])
    t = s.get("type", "")
    if t == "array" and isinstance(s.get("items"), dict):
        n = s.get("minItems")
        inner = type_of(s["items"])
        return f"{inner}[{n}]" if n and n == s.get("maxItems") else f"list of {inner}"
    bounds = []
    if "minimum" in s:
        bounds.append(f">= {s['minimum']}")
    if "exclusiveMinimum" in s:
        bounds.append(f"> {s['exclusiveMinimum']}")
    if "maximum" in s:
        bounds.append(f"<= {s['maximum']}")
    return (t if isinstance(t, str) else "/".join(t)) + (f" ({', '.join(bounds)})" if bounds else "")


def rows(s: dict, prefix: str, required=()):
    for key, sub in s.get("properties", {}).items():
        name = f"{prefix}{key}"
        default = json.dumps(sub["default"]) if "default" in sub and sub["default"] not in ({}, []) else (
            "**required**" if key in required else "")
        desc = sub.get("description", "").replace("|", "\\|").replace("\n", " ")
        yield f"| `{name}` | {type_of(sub) if sub.get('type') != 'object' else 'mapping'} | {default} | {desc} |"
        if sub.get("type") == "object":
            yield from rows(sub, name + ".", sub.get("required", ()))
        items = sub.get("items")
        if isinstance(items, dict) and items.get("type") == "object":
            yield from rows(items, name + "[i].", items.get("required", ()))


def table(s: dict, prefix: str) -> str:
    head = "| key | type | default | meaning |\n|---|---|---|---|\n"
    return head + "\n".join(rows(s, prefix, s.get("required", ()))) + "\n"


def main():
    out = ["# Case-file reference", "",
           "Generated from the schemas the loader validates with (`python tools/case_reference.py`).",
           "Unknown keys are errors. Units are SI. `--set key.path=value` overrides any key.", ""]
    top = dict(schema.CASE_SCHEMA)
    props = {k: v for k, v in top["properties"].items() if k not in ("fluid", "structure")}
    out += ["## Common sections", "", table({"properties": props, "required": top["required"]}, ""), ""]
    for role in ("fluid", "structure"):
        for name in registry.solver_names(role):
            try:
                s = solver_schema(role, name)
            except (ImportError, AttributeError) as exc:
                out += [f"## `{role}: {{solver: {name}}}`", "", f"(schema not available: {exc})", ""]
                continue
            out += [f"## `{role}: {{solver: {name}}}`", "", table(s, f"{role}."), ""]
    print("\n".join(out))


if __name__ == "__main__":
    main()
