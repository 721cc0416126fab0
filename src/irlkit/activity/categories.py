"""Category rules in ActivityWatch's format and the mapping from categories to analysis groups."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from irlkit._arrays import IntArray

__all__ = [
    "DEFAULT_GROUPS",
    "MAX_REGEX_LENGTH",
    "MAX_REPEAT",
    "OTHER",
    "UNCATEGORIZED",
    "CategoryRule",
    "GroupMap",
    "RulesError",
    "categorize",
    "compile_rule_regex",
    "default_rules",
    "default_rules_text",
    "load_rules",
    "parse_rules",
]

UNCATEGORIZED: tuple[str, ...] = ("Uncategorized",)

#: A rule's regex may be at most this many characters long.
MAX_REGEX_LENGTH = 10_000
#: ... and repeat an item at most this many times (``a{4294967296}`` is refused before compiling).
MAX_REPEAT = 10_000
_REPEAT = re.compile(r"\{\s*(\d+)\s*(?:,\s*(\d*)\s*)?\}")

#: The analysis groups when none are given: top-level category -> group; everything else is Other.
DEFAULT_GROUPS: dict[str, tuple[str, ...]] = {
    "Work": ("Work",),
    "Entertainment": ("Entertainment",),
}
OTHER = "Other"


class RulesError(ValueError):
    """Category rules that cannot be used (bad JSON, a missing field, an invalid regex)."""


def compile_rule_regex(regex: str, flags: int, where: str) -> re.Pattern[str]:
    """Compile a rule's regex within :data:`MAX_REGEX_LENGTH` and :data:`MAX_REPEAT`."""
    if len(regex) > MAX_REGEX_LENGTH:
        raise RulesError(
            f"{where}: field 'regex' is {len(regex)} characters; at most {MAX_REGEX_LENGTH}"
        )
    for m in _REPEAT.finditer(regex):
        n = max(int(g) for g in m.groups() if g)
        if n > MAX_REPEAT:
            raise RulesError(
                f"{where}: field 'regex' repeats {n} times ({m.group(0)!r}); at most {MAX_REPEAT}"
            )
    try:
        return re.compile(regex, flags)
    except (re.error, OverflowError, RecursionError, MemoryError) as e:
        raise RulesError(f"{where}: field 'regex' {regex[:80]!r} is invalid: {e}") from None


@dataclass(frozen=True)
class CategoryRule:
    """One category: a hierarchical name and (optionally) the regex that selects it."""

    name: tuple[str, ...]
    pattern: re.Pattern[str] | None


def parse_rules(obj: Any, *, source: str = "rules") -> list[CategoryRule]:
    """Rules from ActivityWatch's JSON: ``{"categories": [{"name": [...], "rule": {...}}]}``.

    A bare list of categories is accepted too. Rules of type ``none`` (a parent with no regex of
    its own) select nothing. ``ignore_case`` defaults to False, as in ActivityWatch.
    """
    cats = obj.get("categories") if isinstance(obj, dict) else obj
    if not isinstance(cats, list):
        raise RulesError(f"{source}: expected {{'categories': [...]}} or a list of categories")
    rules = []
    for i, c in enumerate(cats):
        where = f"{source}: category {i}"
        if not isinstance(c, dict):
            raise RulesError(f"{where} is not an object")
        name = c.get("name")
        if isinstance(name, str):
            name = [name]
        if not isinstance(name, list) or not name or not all(isinstance(n, str) for n in name):
            raise RulesError(f"{where}: field 'name' must be a non-empty list of strings")
        rule = c.get("rule", {"type": None})
        if not isinstance(rule, dict):
            raise RulesError(f"{where} ({'/'.join(name)}): field 'rule' must be an object")
        rtype = rule.get("type")
        pattern = None
        if rtype == "regex":
            regex = rule.get("regex")
            if not isinstance(regex, str) or not regex:
                raise RulesError(
                    f"{where} ({'/'.join(name)}): field 'regex' must be a non-empty string"
                )
            flags = re.IGNORECASE if rule.get("ignore_case", False) else 0
            pattern = compile_rule_regex(regex, flags, f"{where} ({'/'.join(name)})")
        elif rtype not in (None, "none"):
            raise RulesError(f"{where} ({'/'.join(name)}): rule type {rtype!r} is not supported")
        rules.append(CategoryRule(tuple(name), pattern))
    return rules


def load_rules(path: str | os.PathLike[str]) -> list[CategoryRule]:
    """Read category rules from a JSON file (ActivityWatch's settings export format)."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RulesError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RulesError(f"{path}: is a directory, not a rules file") from None
    except PermissionError:
        raise RulesError(f"{path}: cannot be read: permission denied") from None
    except UnicodeDecodeError as e:
        raise RulesError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise RulesError(f"{path}: malformed JSON at line {e.lineno}: {e.msg}") from None
    except RecursionError:
        raise RulesError(f"{path}: nested too deeply to be a rules file") from None
    except OSError as e:
        raise RulesError(f"{path}: cannot be read: {e.strerror or e}") from None
    return parse_rules(obj, source=str(path))


def default_rules_text() -> str:
    """The shipped default rules as JSON text (copy and edit them: ``--rules FILE``)."""
    return resources.files("irlkit.activity").joinpath("data/default_rules.json").read_text("utf-8")


def default_rules() -> list[CategoryRule]:
    """The shipped default rules (``irlkit/activity/data/default_rules.json``)."""
    return parse_rules(json.loads(default_rules_text()), source="default_rules.json")


def categorize(
    rules: Sequence[CategoryRule], texts: Sequence[Sequence[str]]
) -> list[tuple[str, ...]]:
    """The category of each event: the deepest rule whose regex matches any of its strings.

    ``texts[i]`` holds the strings of event ``i`` (app, title, url). Ties in depth go to the rule
    listed first. No match gives ``("Uncategorized",)``. Repeated string tuples are matched once.
    """
    active = [r for r in rules if r.pattern is not None]
    cache: dict[tuple[str, ...], tuple[str, ...]] = {}
    out = []
    for t in texts:
        key = tuple(t)
        hit = cache.get(key)
        if hit is None:
            best: tuple[str, ...] | None = None
            for r in active:
                assert r.pattern is not None
                if (best is None or len(r.name) > len(best)) and any(
                    r.pattern.search(s) for s in key if s
                ):
                    best = r.name
            hit = best if best is not None else UNCATEGORIZED
            cache[key] = hit
        out.append(hit)
    return out


@dataclass(frozen=True)
class GroupMap:
    """Analysis groups, each a list of category prefixes; unmatched categories go to ``other``.

    A category belongs to the group with the longest matching prefix (``"Work"`` matches
    ``Work > Programming``; ``"Work/Email"`` is more specific). Groups are numbered in order,
    ``other`` last.
    """

    groups: tuple[tuple[str, tuple[tuple[str, ...], ...]], ...]
    other: str = OTHER

    @staticmethod
    def from_mapping(
        mapping: Mapping[str, Sequence[str]] | None = None, other: str = OTHER
    ) -> GroupMap:
        """``{"Work": ["Work", "Comms/Email"], ...}``; ``/`` separates levels of a category."""
        mapping = DEFAULT_GROUPS if mapping is None else mapping
        if not mapping:
            raise ValueError("groups: at least one group is needed")
        gs = []
        for g, prefixes in mapping.items():
            if not g or g == other:
                raise ValueError(f"groups: {g!r} is not a valid group name")
            if isinstance(prefixes, str):
                prefixes = [prefixes]
            if not prefixes:
                raise ValueError(f"groups: group {g!r} has no categories")
            gs.append((g, tuple(tuple(p.split("/")) for p in prefixes)))
        return GroupMap(tuple(gs), other)

    @staticmethod
    def parse(specs: Sequence[str] | None) -> GroupMap:
        """From CLI specs ``["Work=Work,Comms", "Entertainment=Media"]``."""
        if not specs:
            return GroupMap.from_mapping()
        mapping: dict[str, list[str]] = {}
        for spec in specs:
            name, sep, cats = spec.partition("=")
            if not sep or not name.strip() or not cats.strip():
                raise ValueError(f"groups: {spec!r} is not NAME=CATEGORY[,CATEGORY...]")
            mapping[name.strip()] = [c.strip() for c in cats.split(",") if c.strip()]
        return GroupMap.from_mapping(mapping)

    @property
    def names(self) -> tuple[str, ...]:
        return (*(g for g, _ in self.groups), self.other)

    def group_of(self, category: tuple[str, ...]) -> int:
        best, depth = len(self.groups), 0
        for j, (_, prefixes) in enumerate(self.groups):
            for p in prefixes:
                if len(p) > depth and category[: len(p)] == p:
                    best, depth = j, len(p)
        return best

    def assign(self, categories: Sequence[tuple[str, ...]]) -> IntArray:
        """``(E,)`` group index of each category."""
        cache: dict[tuple[str, ...], int] = {}
        for c in set(categories):
            cache[c] = self.group_of(c)
        return np.fromiter((cache[c] for c in categories), dtype=np.int64, count=len(categories))
