"""Case files: YAML read with a safe loader, validated by JSON Schema, defaults filled in.

Why jsonschema: Debian ships it (python3-jsonschema, pure Python, on Debian 12 and 13), it is the
reference implementation of a standard schema language (the solver packages describe their keys in plain
data, with types, ranges, enums, defaults and units in descriptions), and every error carries the exact key
path, which we map back to the YAML line through the composed node tree.

Every problem is reported as a `CaseError` whose text names the file, the line, the key path and what was
expected; the CLI prints it and exits with code 2.
"""
from __future__ import annotations

import copy
import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import jsonschema
import yaml

from coupler import schema as common_schema

ROLES = ("fluid", "structure")


class CaseError(Exception):
    """Invalid input. `str(err)` is the complete user-facing message."""

    def __init__(self, message: str, key_path: tuple = ()):
        super().__init__(message)
        self.key_path = tuple(key_path)


class CaseInputError(CaseError):
    """Raised by solvers when a value passes the schema but is still wrong (e.g. a support point that is not
    on the structure). The participant reports it; the run exits with code 2. `key_path` locates it."""


# --------------------------------------------------------------------------------------------- YAML reading
class _StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (a silent override is a classic case-file mistake)."""


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_StrictSafeLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.1 (PyYAML) reads 1e-3 (no dot) as a string; engineers write it everywhere, so accept it as a number.
_StrictSafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


# Limits on what a case file may be (a hostile or broken file is refused in well under a second, with
# bounded memory, instead of exhausting the recursion limit or expanding an alias bomb): the file's size,
# nesting depth, and the number of nodes once aliases are expanded. The shipped cases have at most 340
# nodes, depth 5 and 4 KB.
MAX_CASE_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 20_000
# Largest magnitude of a number: any physical input in SI units is far below; above it, products of two
# inputs (k x^2, rho v^2 A) overflow float64 at run time.
MAX_MAGNITUDE = 1.0e100


def _check_structure(path: Path, text: str) -> None:
    """Depth, event count and alias-expanded size of the YAML text, from the event stream (iterative:
    no recursion, no construction). Raises CaseError naming the line."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_CASE_BYTES:
        raise CaseError(f"{path}: the case file is larger than {MAX_CASE_BYTES >> 10} KiB (not a case file?)")
    depth, events = 0, 0
    sizes: dict[str, int] = {}            # anchor -> expanded node count of the anchored node
    stack: list[list] = []                # open collections: [anchor, expanded count so far]
    # libyaml's event parser where Debian ships it (20x faster than the pure-Python one: the limits are
    # reached in milliseconds); the events are the same
    parser = yaml.CSafeLoader if getattr(yaml, "__with_libyaml__", False) else _StrictSafeLoader
    for event in yaml.parse(text, Loader=parser):
        events += 1
        if events > MAX_NODES:
            raise CaseError(f"{path}:{event.start_mark.line + 1}: more than {MAX_NODES} YAML nodes "
                            f"(not a case file?)")
        if isinstance(event, yaml.AliasEvent):
            count = sizes.get(event.anchor, 1)
        elif isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise CaseError(f"{path}:{event.start_mark.line + 1}: nesting deeper than {MAX_DEPTH} levels "
                                f"(not a case file?)")
            stack.append([event.anchor, 1])
            continue
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
            anchor, count = stack.pop()
            if anchor:
                sizes[anchor] = count
        elif isinstance(event, yaml.ScalarEvent):
            count = 1
            if event.anchor:
                sizes[event.anchor] = 1
        else:
            continue
        if stack:
            stack[-1][1] += count
            if stack[-1][1] > MAX_NODES:
                raise CaseError(f"{path}:{event.start_mark.line + 1}: the aliases (*name) expand to more than "
                                f"{MAX_NODES} YAML nodes (an alias bomb?)")


class _LineIndex:
    """Maps key paths to 1-based line numbers of the YAML source (via the composed node tree)."""

    def __init__(self, root):
        self.lines: dict[tuple, int] = {}
        if root is not None:
            self._walk(root, ())

    def _walk(self, node, path):
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                key = key_node.value
                self.lines[path + (key,)] = key_node.start_mark.line + 1
                self._walk(value_node, path + (key,))
                self.lines[path + (key,)] = key_node.start_mark.line + 1
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self._walk(item, path + (i,))

    def line(self, path: tuple) -> int | None:
        path = tuple(path)
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path)


def _format_path(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


@dataclass
class Case:
    """A validated case: `data` is the resolved dict (defaults filled in)."""

    path: Path
    data: dict
    overrides: dict = field(default_factory=dict)

    @property
    def dir(self) -> Path:
        return self.path.parent

    def __getitem__(self, key):
        return self.data[key]

    def input_error(self, exc: "CaseInputError") -> CaseError:
        """A check's error located in this case file (file:line: key: message)."""
        reporter = getattr(self, "_reporter", None)
        return reporter.error(exc.key_path, str(exc)) if reporter else CaseError(f"{self.path}: {exc}", exc.key_path)

    def results_dir(self, output: str | None = None) -> Path:
        return Path(output) if output else Path(self.data["output"]["dir"])

    def dump(self) -> str:
        header = f"# resolved case from {self.path}"
        if self.overrides:
            header += "\n# overrides: " + " ".join(f"{k}={v!r}" for k, v in self.overrides.items())
        return header + "\n" + yaml.safe_dump(self.data, sort_keys=False, default_flow_style=None, width=110)


# ---------------------------------------------------------------------------------------------- the loader
class _Reporter:
    def __init__(self, path: Path, index: _LineIndex, overrides: dict):
        self.path, self.index, self.overrides = path, index, overrides

    def where(self, key_path) -> str:
        key_path = tuple(key_path)
        for depth in range(len(key_path), 0, -1):
            dotted = ".".join(str(p) for p in key_path[:depth])
            if dotted in self.overrides:
                return f"--set {dotted}={self.overrides[dotted]!r} (case {self.path})"
        line = self.index.line(key_path)
        return f"{self.path}:{line}" if line else f"{self.path}"

    def error(self, key_path, message) -> CaseError:
        return CaseError(f"{self.where(key_path)}: {_format_path(key_path)}: {message}", key_path)


def _parse_override(text: str) -> tuple[list, object, str]:
    if "=" not in text:
        raise CaseError(f"--set {text!r}: expected key.path=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise CaseError(f"--set {text!r}: empty key in {key!r}")
    try:
        _check_structure(Path(f"--set {key}"), raw)
        value = yaml.load(raw, Loader=_StrictSafeLoader) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise CaseError(f"--set {text!r}: value is not valid YAML ({exc.problem})") from None
    parts = [int(p) if p.isdigit() else p for p in key.split(".")]
    return parts, value, key


def _apply_override(data: dict, parts: list, value, key: str):
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(node, list):
            if not isinstance(part, int) or part >= len(node):
                raise CaseError(f"--set {key}: index {part} out of range")
            node = node[part]
            continue
        if not isinstance(node, dict):
            raise CaseError(f"--set {key}: {'.'.join(map(str, parts[:i]))} is not a mapping")
        if part not in node or node[part] is None:
            node[part] = [] if isinstance(nxt, int) else {}
        node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        if not isinstance(last, int) or last > len(node):
            raise CaseError(f"--set {key}: index {last} out of range")
        if last == len(node):
            node.append(value)
        else:
            node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise CaseError(f"--set {key}: parent is not a mapping")


def _non_finite(data, path=()):
    if isinstance(data, float) and not math.isfinite(data):
        yield path, "NaN or infinity is not a valid value"
    elif isinstance(data, (int, float)) and not isinstance(data, bool) and abs(data) > MAX_MAGNITUDE:
        shown = f"{data:.3g}" if isinstance(data, float) else f"an integer of {len(str(abs(data)))} digits"
        yield path, f"{shown} is too large (|value| > {MAX_MAGNITUDE:g}: it would overflow at run time)"
    elif isinstance(data, dict):
        for k, v in data.items():
            yield from _non_finite(v, path + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _non_finite(v, path + (i,))


def solver_schema(role: str, solver: str) -> dict:
    """The JSON schema of a role section for one solver: common keys + the solver's own keys."""
    from coupler import registry  # local import: registry imports solver schema modules lazily

    own = registry.solver_schema(role, solver)
    section = copy.deepcopy(common_schema.role_common(role))
    section["properties"].update(copy.deepcopy(own.get("properties", {})))
    section["required"] = sorted(set(section.get("required", [])) | set(own.get("required", [])))
    for key in ("allOf", "anyOf", "oneOf", "if", "then", "else", "dependentRequired"):
        if key in own:
            section[key] = copy.deepcopy(own[key])
    return section


def full_schema(data: dict, reporter: _Reporter) -> dict:
    from coupler import registry

    schema = copy.deepcopy(common_schema.CASE_SCHEMA)
    common_schema.select_acceleration(schema, data, reporter.error)
    for role in ROLES:
        section = data.get(role)
        if not isinstance(section, dict):
            continue  # the top-level schema reports the missing/ill-typed section
        solver = section.get("solver")
        known = registry.solver_names(role)
        if not isinstance(solver, str):
            raise reporter.error((role, "solver"), f"expected one of {known}" + (
                "" if "solver" in section else " (the key is missing)"))
        if solver not in known:
            hint = difflib.get_close_matches(solver, known, n=1)
            raise reporter.error((role, "solver"), f"unknown solver {solver!r}; expected one of {known}"
                                 + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        schema["properties"][role] = solver_schema(role, solver)
    return schema


def _describe(error: jsonschema.ValidationError, reporter: _Reporter) -> CaseError:
    path = tuple(error.absolute_path)
    schema = error.schema
    if error.validator == "additionalProperties":
        allowed = sorted(schema.get("properties", {}))
        extra = [k for k in error.instance if k not in schema.get("properties", {})]
        key = extra[0]
        hint = difflib.get_close_matches(str(key), allowed, n=1)
        return reporter.error(path + (key,), f"unknown key {key!r}"
                              + (f" (did you mean {hint[0]!r}?)" if hint else "")
                              + f"; allowed here: {', '.join(allowed)}")
    if error.validator == "enum":
        hint = difflib.get_close_matches(str(error.instance), [str(e) for e in error.validator_value], n=1)
        return reporter.error(path, f"{error.instance!r} is not one of {error.validator_value}"
                              + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return reporter.error(path + (missing,), "required key is missing"
                              + (f" ({schema['properties'][missing].get('description')})"
                                 if missing in schema.get("properties", {}) else ""))
    if error.validator == "type":
        expected = error.validator_value
        return reporter.error(path, f"expected {expected if isinstance(expected, str) else ' or '.join(expected)}"
                              f", got {type(error.instance).__name__} {error.instance!r}")
    description = schema.get("description")
    return reporter.error(path, error.message + (f" ({description})" if description else ""))


def _best_error(errors):
    """The most specific error first: deepest path, and schema-branch errors expanded."""
    flat = []
    for err in errors:
        if err.context:
            flat.extend(_best_error(err.context)[:1] or [err])
        else:
            flat.append(err)
    return sorted(flat, key=lambda e: (-len(e.absolute_path), str(list(e.absolute_path))))


def fill_defaults(schema: dict, data):
    """Insert `default` values of the schema for missing keys, recursively (objects and arrays)."""
    if isinstance(data, dict) and schema.get("type") == "object":
        for key, sub in schema.get("properties", {}).items():
            if key not in data and "default" in sub:
                data[key] = copy.deepcopy(sub["default"])
            if key in data:
                fill_defaults(sub, data[key])
    elif isinstance(data, list) and isinstance(schema.get("items"), dict):
        for item in data:
            fill_defaults(schema["items"], item)
    return data


def load_case(path, overrides=(), check_solvers: bool = True) -> Case:
    """Read, override, validate and resolve a case file. Raises `CaseError` with a complete message."""
    path = Path(path)
    if not path.exists():
        raise CaseError(f"{path}: no such case file")
    if path.is_dir():
        raise CaseError(f"{path}: is a folder, expected a YAML case file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(f"{path}: cannot read the case file ({exc})") from None
    try:
        _check_structure(path, text)
        root = yaml.compose(text, Loader=_StrictSafeLoader)
        data = yaml.load(text, Loader=_StrictSafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark else ""
        problem = exc.problem or exc.context or "invalid YAML"
        if "python/" in str(problem) or "could not determine a constructor" in str(problem):
            problem = f"{problem} (only plain YAML data is allowed: no tags that build Python objects)"
        raise CaseError(f"{path}{line}: YAML error: {problem}") from None
    except yaml.YAMLError as exc:
        raise CaseError(f"{path}: YAML error: {exc}") from None
    if data is None:
        raise CaseError(f"{path}:1: the case file is empty")
    if not isinstance(data, dict):
        raise CaseError(f"{path}:1: expected a mapping of sections (case, time, coupling, fluid, structure, "
                        f"output) at the top level, got {type(data).__name__}")
    applied = {}
    for text_override in overrides:
        parts, value, key = _parse_override(text_override)
        _apply_override(data, parts, value, key)
        applied[key] = value
    reporter = _Reporter(path, _LineIndex(root), applied)
    for bad, problem in _non_finite(data):
        raise reporter.error(bad, problem)
    schema = full_schema(data, reporter)
    validator = jsonschema.Draft7Validator(schema)
    errors = _best_error(validator.iter_errors(data))
    if errors:
        raise _describe(errors[0], reporter)
    fill_defaults(schema, data)
    common_schema.check_semantics(data, reporter.error)
    case = Case(path=path, data=data, overrides=applied)
    case._reporter = reporter
    if check_solvers:
        from coupler import registry

        for role in ROLES:
            try:
                registry.solver_check(role, data[role]["solver"], case)
            except CaseInputError as exc:
                raise reporter.error(exc.key_path, str(exc)) from None
    return case
