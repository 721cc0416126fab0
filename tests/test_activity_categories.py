"""Tests of irlkit.activity.categories: ActivityWatch rule semantics and group mapping."""

from __future__ import annotations

import json

import pytest

from irlkit.activity.categories import (
    GroupMap,
    RulesError,
    categorize,
    default_rules,
    default_rules_text,
    parse_rules,
)

RULES = {
    "categories": [
        {"name": ["Work"], "rule": {"type": "regex", "regex": "Code"}},
        {"name": ["Work", "Programming", "Python"], "rule": {"type": "regex", "regex": r"\.py\b"}},
        {"name": ["Media"], "rule": {"type": "regex", "regex": "youtube", "ignore_case": True}},
        {"name": ["Media", "Music"], "rule": {"type": None}},
    ]
}


def test_deepest_match_wins_and_case() -> None:
    rules = parse_rules(RULES)
    got = categorize(
        rules,
        [("Code", "main.py"), ("Code", "README.md"), ("Firefox", "YouTube"), ("code", "x"), ()],
    )
    assert got == [
        ("Work", "Programming", "Python"),
        ("Work",),
        ("Media",),
        ("Uncategorized",),  # "Code" is case-sensitive without ignore_case
        ("Uncategorized",),
    ]


def test_url_is_matched_too() -> None:
    assert categorize(parse_rules(RULES), [("Funny", "https://www.YouTube.com/x")]) == [("Media",)]


@pytest.mark.parametrize(
    ("obj", "match"),
    [
        (
            {"categories": [{"name": ["W"], "rule": {"type": "regex", "regex": "(unclosed"}}]},
            r"category 0 \(W\): field 'regex' '\(unclosed' is invalid",
        ),
        ({"categories": [{"rule": {"type": "regex", "regex": "a"}}]}, r"category 0: field 'name'"),
        ({"categories": [{"name": ["W"], "rule": {"type": "glob"}}]}, r"rule type 'glob'"),
        ({"cats": []}, r"expected"),
    ],
)
def test_bad_rules(obj: object, match: str) -> None:
    with pytest.raises(RulesError, match=match):
        parse_rules(obj)


def test_group_map_prefixes_and_other() -> None:
    g = GroupMap.parse(["Work=Work,Comms/Email", "Fun=Media"])
    assert g.names == ("Work", "Fun", "Other")
    cats = [
        ("Work", "X"),
        ("Comms", "Email"),
        ("Comms", "Chat"),
        ("Media", "Music"),
        ("Uncategorized",),
    ]
    assert g.assign(cats).tolist() == [0, 0, 2, 1, 2]
    with pytest.raises(ValueError, match="NAME=CATEGORY"):
        GroupMap.parse(["Work"])


def test_shipped_rules_parse_and_cover_common_apps() -> None:
    rules = default_rules()
    json.loads(default_rules_text())
    got = categorize(
        rules,
        [
            ("Code", "model.py - irlkit - Visual Studio Code"),
            ("Firefox", "Cats - YouTube", "https://www.youtube.com/watch?v=1"),
            ("Slack", "#general"),
            ("org.gnome.Nautilus", "Downloads - Files"),
        ],
    )
    groups = GroupMap.from_mapping().assign(got).tolist()
    assert groups == [0, 1, 0, 2]
