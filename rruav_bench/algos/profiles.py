"""Reading ``baselines/``: strict YAML, the profile names and their aliases, and a
profile block that extends another.

A block of ``baselines/<method>.yaml`` may hold ``extends: <profile>`` (a block
of the same file) or ``extends: <method>:<profile>`` (another method's file). It
is then its parent's block, resolved first, with its own keys merged in depth: a
mapping (``sim``) merges key by key, any other value (a number, a list) replaces
the parent's. Only the block's own keys are checked here; the merged mapping goes
to the typed configs, which refuse unknown keys as before.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import yaml

#: every profile, in the order the CLI lists them
PROFILES: tuple[str, ...] = ("smoke", "quick", "paper", "levers", "split", "split_dr", "assembled",
                             "assembled_release")
#: the names these profiles had, milestones of the learning log (G22 and G24 in docs/learning-log.md, "gate"),
#: which still read everywhere a profile is named: alias -> profile
PROFILE_ALIASES: dict[str, str] = {"apart": "assembled", "release": "assembled_release"}
#: the key of a block that names the block it extends
EXTENDS_KEY = "extends"


def canonical_profile(name: Any) -> str:
    """The profile ``name`` names (an alias gives its profile); a clear error otherwise."""
    profile = PROFILE_ALIASES.get(name, name) if isinstance(name, str) else name
    if profile not in PROFILES:
        aliases = ", ".join(f"{a} = {p}" for a, p in PROFILE_ALIASES.items())
        raise ValueError(f"unknown profile {name!r}; allowed: {', '.join(PROFILES)}"
                         + (f" (aliases: {aliases})" if aliases else ""))
    return profile


class _StrictLoader(yaml.SafeLoader):
    """YAML without duplicate keys; a merge key (``<<: *anchor``) is allowed and
    the mapping's own keys win over the merged ones."""


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _mapping_no_duplicates(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:  # resolved by construct_mapping
            continue
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ValueError(f"duplicate key {key!r} at line {key_node.start_mark.line + 1}")
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_no_duplicates)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file strictly: duplicate keys and syntax errors (tabs
    included) are one-line ``ValueError``s naming the file."""
    try:
        return yaml.load(path.read_text(), Loader=_StrictLoader)  # a SafeLoader subclass
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a folder, not a YAML file") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ValueError(f"{path}:{where}: {problem}") from None
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


def deep_merge(base: Mapping[str, Any], own: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``own``'s keys in: a mapping into a mapping key by key, anything else replaced."""
    out = dict(base)
    for key, value in own.items():
        parent = out.get(key)
        merge = isinstance(value, dict) and isinstance(parent, dict)
        out[key] = deep_merge(parent, value) if merge else value
    return out


def profile_block(baselines: Path, method: str, profile: str,
                  methods: Collection[str]) -> tuple[dict[str, Any], Path]:
    """The block of ``profile`` (or its alias) in ``baselines/<method>.yaml`` with
    every ``extends`` resolved, and the file. ``methods``: the names an ``extends``
    may take a file from. A cycle, or a parent that is not there, is an error
    naming the file, the profile and the chain of blocks."""
    path = baselines / f"{method}.yaml"
    profile = canonical_profile(profile)
    return _resolve(baselines, method, profile, methods, f"{path}[{profile}]", [], {}), path


def _resolve(baselines: Path, method: str, profile: str, methods: Collection[str], origin: str,
             chain: list[str], files: dict[Path, dict[str, Any]]) -> dict[str, Any]:
    """The block, its parents merged in; ``origin``: the block asked for, ``chain``: the
    blocks that led here (``file[profile]``, the first one first)."""
    path = baselines / f"{method}.yaml"
    node = f"{path.name}[{profile}]"
    trail = " -> ".join([*chain, node])
    if node in chain:
        raise ValueError(f"{origin}: extends in a cycle: {trail}")
    if path not in files:
        files[path] = _profiles_of(path)
    data = files[path]
    if profile not in data:
        if not chain:
            raise ValueError(f"{path}: no profile {profile!r}")
        raise ValueError(f"{origin}: no block {profile!r} in {path} to extend ({trail})")
    block = data[profile] or {}
    if not isinstance(block, dict):
        raise ValueError(f"{path}[{profile}]: expected a mapping of hyper-parameters, "
                         f"got {type(block).__name__}")
    if EXTENDS_KEY not in block:
        return dict(block)
    try:
        parent_method, parent = _parent(block[EXTENDS_KEY], method, methods)
    except ValueError as err:
        via = f" ({trail})" if chain else ""
        raise ValueError(f"{path}[{profile}].{EXTENDS_KEY}: {err}{via}") from None
    own = {k: v for k, v in block.items() if k != EXTENDS_KEY}
    return deep_merge(_resolve(baselines, parent_method, parent, methods, origin, [*chain, node], files), own)


def _parent(value: Any, method: str, methods: Collection[str]) -> tuple[str, str]:
    """``(method, profile)`` of an ``extends`` value: ``profile`` or ``method:profile``."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{value!r}; expected a profile or <method>:<profile>")
    other, _, name = value.rpartition(":")
    if other and other not in methods:
        raise ValueError(f"unknown method {other!r}; allowed: {', '.join(methods)}")
    return other or method, canonical_profile(name)


def _profiles_of(path: Path) -> dict[str, Any]:
    data = read_yaml(path)
    return check_block_names(path, data) if isinstance(data, dict) else {}


def check_block_names(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    """``data``, a file's blocks, once every top-level key is a profile's name (none an alias)."""
    for name in data:
        if name in PROFILE_ALIASES:
            raise ValueError(f"{path}: the block {name!r} is named by an alias; "
                             f"name it {PROFILE_ALIASES[name]!r}")
        if name not in PROFILES:
            raise ValueError(f"{path}: unknown profile block {name!r}; allowed: {', '.join(PROFILES)}")
    return data
