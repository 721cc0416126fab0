"""Tests of irlkit.activity.categories: ActivityWatch rule semantics and group mapping."""

from __future__ import annotations

import json
from pathlib import Path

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


# --- hardening and phone package names ---------------------------------------------------------


def test_regex_size_limits_are_named() -> None:
    from irlkit.activity.categories import MAX_REGEX_LENGTH, RulesError

    def rules(regex: str) -> dict[str, object]:
        return {"categories": [{"name": ["W"], "rule": {"type": "regex", "regex": regex}}]}

    for regex in ("a{4294967296}", "a{1,4294967296}", "(ab){10001}"):
        with pytest.raises(RulesError, match=r"category 0 \(W\): field 'regex' repeats"):
            parse_rules(rules(regex))
    with pytest.raises(RulesError, match="characters; at most"):
        parse_rules(rules("a" * (MAX_REGEX_LENGTH + 1)))
    assert parse_rules(rules("a{3,5}"))[0].pattern is not None


def test_rules_file_errors_are_named(tmp_path: Path) -> None:
    from irlkit.activity.categories import RulesError, load_rules

    with pytest.raises(RulesError, match="is a directory"):
        load_rules(tmp_path)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(RulesError, match=r"deep\.json: nested too deeply"):
        load_rules(deep)
    latin = tmp_path / "latin.json"
    latin.write_bytes('{"categories": [{"name": ["Caf\xe9"]}]}'.encode("latin-1"))
    with pytest.raises(RulesError, match=r"latin\.json: not UTF-8 text"):
        load_rules(latin)


@pytest.mark.parametrize(
    ("package", "category"),
    [
        ("com.android.chrome", ("Other", "Browsing")),
        ("org.mozilla.firefox", ("Other", "Browsing")),
        ("com.google.android.youtube", ("Entertainment", "Video")),
        ("com.netflix.mediaclient", ("Entertainment", "Video")),
        ("com.vimeo.android.videoapp", ("Entertainment", "Video")),
        ("com.instagram.android", ("Entertainment", "Social Media")),
        ("com.zhiliaoapp.musically", ("Entertainment", "Social Media")),
        ("com.whatsapp", ("Other", "Messaging")),
        ("org.telegram.messenger", ("Other", "Messaging")),
        ("com.microsoft.office.word", ("Work", "Writing")),
        ("com.google.android.apps.docs", ("Work", "Writing")),
        ("com.Slack", ("Work", "Communication")),
        ("com.google.android.gm", ("Work", "Communication")),
        ("com.termux", ("Work", "Programming")),
        ("com.github.android", ("Work", "Programming")),
        ("com.spotify.music", ("Entertainment", "Music")),
    ],
)
def test_default_rules_know_common_phone_packages(package: str, category: tuple[str, ...]) -> None:
    # as the Android app reports them: a localised label, the package name, the activity class
    (got,) = categorize(default_rules(), [("Étiquette", "", package)])
    assert got == category
