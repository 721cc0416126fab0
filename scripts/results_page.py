"""Render ``docs/results.md`` and the README's results table from ``benchmarks/results/*.json``.

Each record is one run or benchmark written by ``python benchmarks/record.py NAME -- COMMAND``
(its result, command, date, commit, machine and load). This script types no number: every value
on the page is read from a record, so none can drift from what was measured.

    python scripts/results_page.py            # write docs/results.md and the README's block
    python scripts/results_page.py --check    # exit 1 if either differs from what it would write
"""

from __future__ import annotations

import argparse
import json
import string
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAGE = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
START = "<!-- results:start -->"
END = "<!-- results:end -->"


@dataclass(frozen=True)
class Spec:
    """How one record is shown: its title, what it measures, its headline and its key values.

    ``headline`` and the second item of each ``keys`` pair are format strings whose fields are
    paths into the record's result: ``a.b`` for nested keys, ``a[2]`` for a list's item and
    ``a[label=auto]`` for the item of a list of objects whose ``label`` is ``auto``.
    """

    title: str
    what: str
    headline: str
    keys: tuple[tuple[str, str], ...]


_SAMPLED = (
    (
        "re-optimised policy: success (mean length)",
        "{reoptimized_success_rate:.3f} ({reoptimized_mean_length:.1f})",
    ),
    (
        "improved policy: success (mean length)",
        "{improved_success_rate:.3f} ({improved_mean_length:.1f})",
    ),
    ("expert: success (mean length)", "{expert_success_rate:.3f} ({expert_mean_length:.1f})"),
    ("negated reward, re-optimised", "{control_negated_reoptimized_success_rate:.3f}"),
    (
        "centred random rewards, re-optimised (mean)",
        "{control_random_reoptimized_success_rate:.3f}",
    ),
    ("negated reward, improved", "{control_negated_improved_success_rate:.3f}"),
    ("centred random rewards, improved (mean)", "{control_random_improved_success_rate:.3f}"),
    ("EPIC distance to the true reward", "{epic_true:.4f}"),
    ("held-out constraint satisfaction", "{heldout_constraint_satisfaction:.3f}"),
    ("the expert's, under the true reward", "{expert_true_reward_satisfaction:.3f}"),
    ("LP status", "{lp_status}"),
)
_DEMOS = (
    (
        "mlirl, re-optimised: success (mean length)",
        "{mlirl.reoptimized_success_rate:.3f} ({mlirl.reoptimized_mean_length:.1f})",
    ),
    ("negated reward, re-optimised", "{mlirl.control_negated_reoptimized_success_rate:.3f}"),
    (
        "centred random rewards, re-optimised (mean)",
        "{mlirl.control_random_reoptimized_success_rate:.3f}",
    ),
    ("EPIC distance to the true reward", "{mlirl.epic_true:.4f}"),
    ("held-out satisfaction", "{mlirl.heldout_satisfaction:.3f}"),
    (
        "planned success from the demonstrated starts",
        "{mlirl.planned_success_rate_from_demonstrated_starts:.3f}",
    ),
)

SPECS: dict[str, Spec] = {
    "gridworld": Spec(
        "NR00 grid world",
        "NR00 section 3 on the 5x5 grid world: the finite-state LP at lambda = 0 and at the "
        "phase transition's lambda (auto), judged by policy agreement, EVD and the correlation "
        "with the true reward.",
        "Pearson with the true reward {results[label=auto].pearson_true:.3f} (lambda auto), "
        "policy agreement {results[label=auto].policy_agreement:.3f}",
        (
            ("lambda0 (phase transition)", "{lambda0:.4f}"),
            (
                "lambda = 0: agreement, EVD, Pearson",
                "{results[label=0].policy_agreement:.3f}, {results[label=0].evd:.3g}, "
                "{results[label=0].pearson_true:.3f}",
            ),
            (
                "lambda = 0: EVD under the least favourable tie-break",
                "{results[label=0].evd_worst_tie:.3f}",
            ),
            (
                "lambda auto: agreement, EVD, Pearson",
                "{results[label=auto].policy_agreement:.3f}, {results[label=auto].evd:.3g}, "
                "{results[label=auto].pearson_true:.3f}",
            ),
            (
                "LP certificate (max violation), lambda auto",
                "{results[label=auto].max_violation:.1e}",
            ),
        ),
    ),
    "mountaincar": Spec(
        "MountainCar, step bases",
        "The default experiment (`make run`): 9 step bases over position, an expert cloned "
        "from 20 planner episodes, exact rollout values at 5,000 sampled states, the LP of "
        "eq. 13; the recovered reward re-optimised by the planner and run on the true task.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}), EPIC {epic_true:.3f}",
        _SAMPLED,
    ),
    "mountaincar-nr00": Spec(
        "MountainCar, NR00 task 1",
        "NR00 section 4 on MountainCar: 26 Gaussians over position, the 120x120 planner as the "
        "expert, 5,000 uniform states.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}), EPIC {epic_true:.2f}",
        _SAMPLED,
    ),
    "acrobot": Spec(
        "Acrobot, step bases",
        "12x12 step bases over the two angles, the rollout expert (the 21^4 planner improved "
        "by one step of exact lookahead), on-policy states, gamma 0.99.",
        "re-optimised success {reoptimized_success_rate:.3f} (negated "
        "{control_negated_reoptimized_success_rate:.3f}, centred random "
        "{control_random_reoptimized_success_rate:.3f}); improved {improved_success_rate:.3f} "
        "(centred random {control_random_improved_success_rate:.3f}), EPIC {epic_true:.3f}",
        _SAMPLED,
    ),
    "mountaincar-demos": Spec(
        "MountainCar from 20 human-like episodes",
        "IRL from demonstrations as they are: 20 episodes of the human-like keyboard "
        "demonstrator, the default method (mlirl), the reward re-optimised by the 150x150 "
        "planner and run from 1,000 starts.",
        "mlirl re-optimised success {mlirl.reoptimized_success_rate:.3f} (negated "
        "{mlirl.control_negated_reoptimized_success_rate:.3f}), EPIC {mlirl.epic_true:.3f}",
        _DEMOS,
    ),
    "acrobot-demos": Spec(
        "Acrobot from 20 human-like episodes",
        "IRL from demonstrations as they are on Acrobot: 20 episodes of the human-like keyboard "
        "demonstrator, the default method (mlirl), the reward re-optimised by the 21^4 planner "
        "and run from 1,000 starts.",
        "mlirl re-optimised success {mlirl.reoptimized_success_rate:.3f} (negated "
        "{mlirl.control_negated_reoptimized_success_rate:.3f}), EPIC {mlirl.epic_true:.3f}",
        _DEMOS,
    ),
    "continuous-grid": Spec(
        "Continuous grid, NR00 section 5",
        "The reward of NR00's continuous grid recovered from trajectories (225 Gaussians), "
        "judged by the disagreement of its optimal policy with the true one on held-out "
        "states, the mean over 5 runs (NR00 report 3-10%).",
        "disagreement {disagreement[0]:.3f} after 1 iteration, {disagreement[24]:.3f} after 25",
        (
            (
                "disagreement after 1, 15 and 25 iterations",
                "{disagreement[0]:.3f}, {disagreement[14]:.3f}, {disagreement[24]:.3f}",
            ),
            ("mean over the last 10 iterations", "{mean_disagreement_last_10:.3f}"),
            (
                "the basis's floor (the true reward projected on it)",
                "{projected_reward_disagreement:.4f}",
            ),
            ("LP certificate (max violation), last iteration", "{max_violation:.1e}"),
        ),
    ),
    "gym-cartpole": Spec(
        "CartPole-v1 through the Gymnasium adapter",
        "Any state-settable Gymnasium env: the expert cloned from 20 planner episodes, the "
        "sampled-state LP over 8x8 step bases on two state dimensions, every reward "
        "re-optimised by the planner and run on the env from 100 starts; the mean return is "
        "the env's own (500 at most). This run's random controls are uncentred draws.",
        "recovered mean return {reoptimized_mean_return:.1f} (negated "
        "{control_negated_reoptimized_mean_return:.1f}, random "
        "{control_random_reoptimized_mean_return:.1f})",
        (
            ("recovered reward, re-optimised: mean return", "{reoptimized_mean_return:.1f}"),
            ("expert: mean return", "{expert_mean_return:.1f}"),
            ("negated reward: mean return", "{control_negated_reoptimized_mean_return:.1f}"),
            (
                "random rewards: mean return (each)",
                "{control_random_reoptimized_mean_return:.1f} "
                "({control_random_reoptimized_mean_return_each})",
            ),
            ("Pearson with the env's reward as paid", "{pearson_true:.3f}"),
            ("EPIC distance to the env's reward", "{epic_true:.2f}"),
        ),
    ),
    "activity-breaks": Spec(
        "Activity: how long a break must be",
        "30 simulated days of the needs-real-breaks persona, whose reward of starting work "
        "depends on the length of the break before; the analysis with break-length buckets "
        "0, 5, 10 and 20 minutes, compared with the persona's true reward.",
        "shortest break that restores work {break_restores_minutes:g} min (true "
        "{break_restores_minutes_true:g}), Spearman {spearman_true:.3f}",
        (
            (
                "shortest break after which starting work is about its best (true), minutes",
                "{break_restores_minutes:g} ({break_restores_minutes_true:g})",
            ),
            ("Spearman with the true reward", "{spearman_true:.3f}"),
            ("states compared", "{n_states_compared}"),
            (
                "profile-likelihood intervals covering the truth",
                "{profile_interval_coverage_true:.2f}",
            ),
            ("bootstrap intervals covering the truth", "{bootstrap_interval_coverage_true:.2f}"),
        ),
    ),
    "bench-rollout-expert": Spec(
        "Rollout expert: racing the rollouts",
        "Acrobot's rollout expert (the 21^4 planner improved by exact lookahead): racing the "
        "successors' rollouts until the first finishes, against valuing every successor in "
        "full, on the same decisions.",
        "racing {rollout_expert_ratio:.1f}x faster, identical actions: {identical_actions}",
        (
            ("racing over valuing in full (wall time)", "{rollout_expert_ratio:.2f}"),
            ("identical actions", "{identical_actions}"),
            ("episodes: success (mean length)", "{success_rate:.3f} ({mean_length:.1f})"),
            ("off-policy decisions", "{states}"),
        ),
    ),
    "bench-values": Spec(
        "Value basis against a Gymnasium loop",
        "NR00's mountain car: 26 Gaussians, 5,000 states, every successor, gamma 0.99; "
        "irlkit's batched rollouts against Gymnasium's step loop with the policy and features "
        "precomputed.",
        "`values_ratio` {values_ratio:.0f}x",
        (
            ("values_ratio (baseline CPU s over irlkit wall s)", "{values_ratio:.1f}"),
            ("irlkit seconds (wall)", "{values_seconds:.3f}"),
            ("one thread: ratio", "{values_ratio_one_thread_cpu:.1f}"),
        ),
    ),
    "bench-envs": Spec(
        "Batched simulators against Gymnasium",
        "Batches of 100,000 states stepped by irlkit's compiled MountainCar and Acrobot against "
        "the bare `gym.make(id).unwrapped` loop.",
        "`mountaincar_ratio` {mountaincar_ratio:.0f}x, `acrobot_ratio` {acrobot_ratio:.0f}x",
        (
            (
                "mountaincar_ratio (best round; median)",
                "{mountaincar_ratio:.0f} ({mountaincar_ratio_median:.0f})",
            ),
            (
                "acrobot_ratio (best round; median)",
                "{acrobot_ratio:.0f} ({acrobot_ratio_median:.0f})",
            ),
            (
                "MountainCar steps/s: irlkit, Gymnasium",
                "{mountaincar_irlkit_steps_per_s:.3g}, {mountaincar_gym_steps_per_s:.3g}",
            ),
            (
                "Acrobot steps/s: irlkit, Gymnasium",
                "{acrobot_irlkit_steps_per_s:.3g}, {acrobot_gym_steps_per_s:.3g}",
            ),
        ),
    ),
    "bench-lp": Spec(
        "Structured LP solver against HiGHS",
        "The sampled-state LP of eq. 13 built by the pipeline (Acrobot's 12x12 step grid and "
        "MountainCar's 26 Gaussians), solved by irlkit's structured interior point and by "
        "HiGHS's dual simplex and interior point, 5,000 states; the ratio is against the "
        "faster HiGHS method, in wall time.",
        "Acrobot: {rows[problem=acrobot12].ratio:.0f}x faster than HiGHS, objective gap "
        "{rows[problem=acrobot12].rel_objective_gap:.0e}",
        (
            (
                "Acrobot: irlkit, HiGHS dual simplex, HiGHS interior point (s)",
                "{rows[problem=acrobot12].irlkit.seconds:.2f}, "
                "{rows[problem=acrobot12].highs-ds.seconds:.1f}, "
                "{rows[problem=acrobot12].highs-ipm.seconds:.1f}",
            ),
            (
                "Acrobot: ratio (in CPU time)",
                "{rows[problem=acrobot12].ratio:.1f} ({rows[problem=acrobot12].cpu_ratio:.1f})",
            ),
            (
                "MountainCar: irlkit, HiGHS dual simplex, HiGHS interior point (s)",
                "{rows[problem=mountaincar26].irlkit.seconds:.2f}, "
                "{rows[problem=mountaincar26].highs-ds.seconds:.1f}, "
                "{rows[problem=mountaincar26].highs-ipm.seconds:.1f}",
            ),
            (
                "MountainCar: ratio (in CPU time)",
                "{rows[problem=mountaincar26].ratio:.1f} "
                "({rows[problem=mountaincar26].cpu_ratio:.1f})",
            ),
            ("largest relative objective gap to HiGHS", "{max_rel_objective_gap:.1e}"),
            (
                "irlkit's certified relative duality gap, Acrobot",
                "{rows[problem=acrobot12].irlkit.relative_gap:.1e}",
            ),
        ),
    ),
}


class _PathFormatter(string.Formatter):
    """A formatter whose fields are paths into a record's result (see :class:`Spec`)."""

    def get_field(self, field_name: str, args: Sequence[Any], kwargs: Mapping[str, Any]) -> Any:
        return lookup(kwargs, field_name), field_name


def lookup(obj: Any, path: str) -> Any:
    """The value at ``path`` (``a.b``, ``a[2]``, ``a[label=auto]``) in ``obj``; KeyError if none."""
    for part in path.replace("[", ".[").split("."):
        if not part:
            continue
        if part.startswith("["):
            inner = part[1:-1]
            if "=" in inner:
                key, value = inner.split("=", 1)
                matches = [o for o in obj if isinstance(o, dict) and str(o.get(key)) == value]
                if not matches:
                    raise KeyError(f"{path}: no item with {key} = {value}")
                obj = matches[0]
            else:
                obj = obj[int(inner)]
        else:
            if not isinstance(obj, dict) or part not in obj:
                raise KeyError(f"{path}: no key {part!r}")
            obj = obj[part]
    return obj


def fill(template: str, result: Mapping[str, Any], name: str) -> str:
    """``template`` with its paths read from ``result``; a missing path names the record."""
    try:
        return _PathFormatter().vformat(template, (), result)
    except KeyError as exc:
        raise KeyError(f"benchmarks/results/{name}.json: {exc.args[0]}") from None


def load_records(folder: Path = RESULTS) -> list[dict[str, Any]]:
    """Every record, in the order of :data:`SPECS` and then by name."""
    records = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    for rec, path in zip(records, sorted(folder.glob("*.json")), strict=True):
        for field in ("name", "command", "date", "commit", "machine", "result", "wall_seconds"):
            if field not in rec:
                raise ValueError(f"{path}: the record has no field {field!r}")
    order = {name: i for i, name in enumerate(SPECS)}
    return sorted(records, key=lambda r: (order.get(r["name"], len(order)), r["name"]))


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _value(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return json.dumps(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and len(v) > 10 and all(isinstance(x, int | float) for x in v):
        return f"{len(v)} values from {min(v):.4g} to {max(v):.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def flatten(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """``(dotted key, value)`` for every leaf of ``obj``; lists of numbers stay whole."""
    if isinstance(obj, dict):
        out: list[tuple[str, Any]] = []
        for k in sorted(obj):
            out += flatten(obj[k], f"{prefix}.{k}" if prefix else str(k))
        return out
    if isinstance(obj, list) and any(isinstance(x, dict | list) for x in obj):
        out = []
        for i, x in enumerate(obj):
            out += flatten(x, f"{prefix}[{i}]")
        return out
    return [(prefix, obj)]


def commands(rec: Mapping[str, Any]) -> list[str]:
    """The record's setup commands, then its command."""
    return [s["command"] for s in rec.get("setup", [])] + [rec["command"]]


def headline_table(records: list[dict[str, Any]]) -> str:
    """The README's table: task, command, the number that matters, seconds; then the hardware."""
    rows = ["| task | command | result | seconds (load) |", "|---|---|---|---|"]
    shown = [r for r in records if r["name"] in SPECS]
    for rec in shown:
        spec = SPECS[rec["name"]]
        cmd = "; ".join(commands(rec))
        seconds = rec["wall_seconds"] + sum(s["wall_seconds"] for s in rec.get("setup", []))
        result = _cell(fill(spec.headline, rec["result"], rec["name"]))
        load = max(rec["load_before"], rec["load_after"])
        rows.append(f"| {spec.title} | `{_cell(cmd)}` | {result} | {seconds:.0f} ({load:.1f}) |")
    machines = sorted({_machine(r["machine"]) for r in shown})
    loads = [x for r in shown for x in (r["load_before"], r["load_after"])]
    dates = sorted(r["date"][:10] for r in shown)
    note = (
        f"Seconds are wall time on {' and '.join(machines)}, a machine shared with other work; "
        "in brackets the higher of the 1-minute load averages before and after the command "
        f"({min(loads):.1f} to {max(loads):.1f} over these runs), "
        f"recorded {dates[0]}" + (f" to {dates[-1]}" if dates[-1] != dates[0] else "") + "."
    )
    return "\n".join([*rows, "", note])


def _machine(m: Mapping[str, Any]) -> str:
    mem = f", {m['memory_gb']:g} GB" if m.get("memory_gb") is not None else ""
    return f"{m['cpu']} ({m['cores']} cores{mem})"


def record_section(rec: dict[str, Any]) -> list[str]:
    """One record's section of the results page."""
    spec = SPECS.get(rec["name"])
    lines = [f"## {spec.title if spec else rec['name']}", ""]
    if spec:
        lines += [spec.what, ""]
    lines += ["```", *commands(rec), "```", ""]
    env = ", ".join(f"`{k}={v}`" for k, v in sorted(rec.get("environment", {}).items()))
    cpu = f" ({rec['cpu_seconds']:.1f} CPU s)" if "cpu_seconds" in rec else ""
    lines += [
        f"Recorded {rec['date']} on commit `{rec['commit']}`"
        + (" with changes under `src/`" if rec.get("src_modified") else "")
        + f", {_machine(rec['machine'])}, load average {rec['load_before']:.2f} before and "
        f"{rec['load_after']:.2f} after; {rec['wall_seconds']:.1f} s wall{cpu}"
        + (f"; {env}" if env else "")
        + f". Source: `benchmarks/results/{rec['name']}.json`.",
        "",
    ]
    if spec:
        lines += ["| value | measured |", "|---|---|"]
        lines += [f"| {k} | {_cell(fill(t, rec['result'], rec['name']))} |" for k, t in spec.keys]
        lines.append("")
    leaves = flatten(rec["result"])
    lines += [f'??? note "All {len(leaves)} values of this record"', ""]
    lines += ["    | key | value |", "    |---|---|"]
    lines += [f"    | `{k}` | {_cell(_value(v))} |" for k, v in leaves]
    if rec.get("timings"):
        lines += ["", '??? note "Timings of its stages (seconds)"', ""]
        lines += ["    | stage | seconds |", "    |---|---|"]
        lines += [f"    | `{k}` | {_value(v)} |" for k, v in flatten(rec["timings"])]
    return [*lines, ""]


def results_page(records: list[dict[str, Any]]) -> str:
    """The whole of ``docs/results.md``."""
    lines = [
        "# Results",
        "",
        "<!-- Made by scripts/results_page.py from benchmarks/results/*.json: do not edit. -->",
        "",
        "Every number on this page is read from a record in `benchmarks/results/`, written by "
        "`python benchmarks/record.py NAME -- COMMAND`: it runs the command from the repository "
        "root and keeps its own JSON output (a run folder's `metrics.json` and `timings.json`, "
        "or a benchmark's `--json` line) with the date, the commit, the machine and the load. "
        "`python scripts/results_page.py` renders this page and the README's table from them; "
        "a test checks that both equal what it renders.",
        "",
        "The machine is shared with other work, so each record gives the 1-minute load average "
        "before and after its command: on a loaded machine a command's wall time is longer than "
        "on a quiet one, and the benchmarks' ratios (a wall-clock time against a CPU time) are "
        "lower. The results themselves (success rates, EPIC, LP certificates) do not depend on "
        "the load: the same command and seed give the same `metrics.json`.",
        "",
        headline_table(records),
        "",
    ]
    for rec in records:
        lines += record_section(rec)
    return "\n".join(lines).rstrip() + "\n"


def readme_with_block(readme: str, table: str) -> str:
    """``readme`` with the text between its results markers replaced by ``table``."""
    if readme.count(START) != 1 or readme.count(END) != 1:
        raise ValueError(f"README.md must hold {START} and {END} once each")
    head, rest = readme.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{table}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a change")
    args = parser.parse_args(argv)
    records = load_records()
    page = results_page(records)
    readme = readme_with_block(README.read_text(), headline_table(records))
    stale = [
        p for p, text in ((PAGE, page), (README, readme)) if not p.exists() or p.read_text() != text
    ]
    if args.check:
        for p in stale:
            print(f"{p.relative_to(ROOT)} differs from what scripts/results_page.py renders")
        return 1 if stale else 0
    from irlkit._io import atomic_write_text

    for p, text in ((PAGE, page), (README, readme)):
        if p in stale:
            atomic_write_text(p, text)
            print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
