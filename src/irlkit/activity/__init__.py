"""The reward behind computer activity: ActivityWatch import, rules, timeline, MDP and personas."""

from irlkit.activity.analysis import analyze, analyze_buckets
from irlkit.activity.categories import (
    CategoryRule,
    GroupMap,
    RulesError,
    categorize,
    default_rules,
    default_rules_text,
    load_rules,
    parse_rules,
)
from irlkit.activity.export import (
    ActivityFormatError,
    Bucket,
    TextColumn,
    buckets_from_json,
    load_export,
)
from irlkit.activity.fit import AnalysisConfig, AnalysisResult
from irlkit.activity.localtime import LocalClock, TimeZoneError
from irlkit.activity.model import ActivityData, ActivitySpace, build_mdp, observe
from irlkit.activity.personas import PERSONAS, Persona, get_persona, simulate_export
from irlkit.activity.report import write_run
from irlkit.activity.server import ActivityServerError, read_server
from irlkit.activity.timeline import Timeline, build_timeline
from irlkit.activity.uncategorised import uncategorised_time

__all__ = [
    "PERSONAS",
    "ActivityData",
    "ActivityFormatError",
    "ActivityServerError",
    "ActivitySpace",
    "AnalysisConfig",
    "AnalysisResult",
    "Bucket",
    "CategoryRule",
    "GroupMap",
    "LocalClock",
    "Persona",
    "RulesError",
    "TextColumn",
    "TimeZoneError",
    "Timeline",
    "analyze",
    "analyze_buckets",
    "buckets_from_json",
    "build_mdp",
    "build_timeline",
    "categorize",
    "default_rules",
    "default_rules_text",
    "get_persona",
    "load_export",
    "load_rules",
    "observe",
    "parse_rules",
    "read_server",
    "simulate_export",
    "uncategorised_time",
    "write_run",
]
