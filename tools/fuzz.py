"""Fuzz terrell's parsers and decoders for longer than the test suite does.

The strategies, targets and the worker that judges each case are the suite's (``tests/fuzzing.py``:
the rules a case must keep are in its docstring). Here Hypothesis draws from a seed given on the
command line instead of the test's name, runs as many cases as asked and does not stop at the first
failure: every distinct failure is listed with the first case that showed it.

    .venv/bin/python tools/fuzz.py                       # every target, 300 cases each, seed 0
    .venv/bin/python tools/fuzz.py --cases 5000 --seed 7 --target jpeg --target mp4-inject
    .venv/bin/python tools/fuzz.py --list                # the targets
    .venv/bin/python tools/fuzz.py --save failures/      # each failure's files, to look at or replay

Prints, per target, the cases run, how many succeeded, how many failed with terrell's one-line error
and how many broke a rule; then each distinct failure. Exit status 1 if any case broke a rule.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, seed, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import fuzzing  # noqa: E402 - the suite's strategies, found through the path set just above

#: Characters of a failure's description shown in the summary (the full report is in --save).
SHOWN_CHARACTERS = 3000


@dataclass
class Tally:
    """What became of one target's cases."""

    outcomes: Counter = field(default_factory=Counter)
    failures: dict[str, fuzzing.Verdict] = field(default_factory=dict)
    counts: Counter = field(default_factory=Counter)
    seconds: float = 0.0

    def add(self, verdict: fuzzing.Verdict) -> None:
        self.outcomes["broke a rule" if not verdict.passed else verdict.outcome] += 1
        if not verdict.passed:
            key = failure_key(verdict)
            self.counts[key] += 1
            self.failures.setdefault(key, verdict)


def failure_key(verdict: fuzzing.Verdict) -> str:
    """What makes two failures the same: the exception and the line that raised it (from the
    traceback), or the rule broken with its numbers blotted out."""
    problem = verdict.problems[0]
    frames = re.findall(r'File "([^"]+)", line (\d+)', problem)
    if frames:
        path, line = frames[-1]
        return f"{problem.split(':', 1)[0]} at {Path(path).name}:{line}"
    text = re.sub(r"/\S*?(case-|opencv-temp/)\S*", "PATH", problem.splitlines()[0])
    return re.sub(r"\d+(\.\d+)?", "N", text)[:120]


def fuzz_target(target: fuzzing.Target, cases: int, seed_value: int, worker: fuzzing.Worker) -> Tally:
    """Run ``cases`` cases of ``target`` drawn from ``seed_value`` (no shrinking: each case is judged
    once and kept if it fails)."""
    tally = Tally()

    @seed(seed_value)
    @settings(
        max_examples=cases,
        database=None,
        deadline=None,
        derandomize=False,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(target.strategy())
    def run(case: fuzzing.Case) -> None:
        tally.add(worker.run(case))

    started = time.perf_counter()
    run()
    tally.seconds = time.perf_counter() - started
    return tally


def save(verdict: fuzzing.Verdict, folder: Path) -> Path:
    """The failing case's files and its report, in a new subfolder of ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    number = len(list(folder.glob(f"{verdict.case.target}-*")))
    out = folder / f"{verdict.case.target}-{number:03d}"
    out.mkdir()
    for name, data in verdict.case.files.items():
        (out / name).write_bytes(data)
    (out / "report.txt").write_text(verdict.report() + "\n", encoding="utf-8")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cases", type=int, default=300, metavar="N", help="cases per target (default 300)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="Hypothesis seed (default 0)")
    parser.add_argument(
        "--target",
        action="append",
        choices=sorted(fuzzing.TARGETS),
        metavar="NAME",
        help="a target (repeatable; default all)",
    )
    parser.add_argument("--list", action="store_true", help="list the targets and exit")
    parser.add_argument(
        "--save", type=Path, metavar="DIR", help="write each distinct failure's files and report under DIR"
    )
    options = parser.parse_args(argv)
    if options.list:
        for name, target in fuzzing.TARGETS.items():
            print(f"{name:15} {target.description}")
        return 0

    names = options.target or list(fuzzing.TARGETS)
    worker = fuzzing.Worker()
    started = time.perf_counter()
    try:
        worker.start()
        limit = f"{worker.memory_limit_mib:.0f} MiB" if worker.memory_limit_mib else "none"
        print(f"seed {options.seed}, {options.cases} cases per target, worker address-space limit {limit}")
        print(f"{'target':15} {'cases':>6} {'ok':>6} {'error':>6} {'broke':>6} {'s':>7}")
        tallies = {}
        for name in names:
            tally = fuzz_target(fuzzing.TARGETS[name], options.cases, options.seed, worker)
            tallies[name] = tally
            o = tally.outcomes
            total = sum(o.values())
            print(
                f"{name:15} {total:6} {o['ok']:6} {o['error']:6} {o['broke a rule']:6} {tally.seconds:7.1f}", flush=True
            )
    finally:
        worker.close()
    failures = [
        (name, key, tally.counts[key], verdict)
        for name, tally in tallies.items()
        for key, verdict in tally.failures.items()
    ]
    total_cases = sum(sum(t.outcomes.values()) for t in tallies.values())
    print(f"\n{total_cases} cases in {time.perf_counter() - started:.1f} s; {len(failures)} distinct failure(s)")
    for name, key, count, verdict in failures:
        print(f"\n=== {name}: {key} ({count} case(s))")
        text = verdict.report()
        print(text if len(text) <= SHOWN_CHARACTERS else text[:SHOWN_CHARACTERS] + " …")
        if options.save:
            print(f"saved in {save(verdict, options.save)}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
