"""Two versions of the package side by side: the whole experiment command and the ROS loop.

For a refactor that must not make anything slower: the baseline (a git rev) and the candidate
(this tree by default, or another worktree, or a rev) each run in their own subprocesses with
PYTHONPATH (and the working directory) pointing at that version's tree, on the same
interpreter (``sys.executable``). After one warm-up each (the numba engine compiles on first
use into a cache inside each tree), the versions alternate round by round, A B A B ...:

* **experiment**: the wall time of the whole command, process start to exit (imports, the
  optimal-steps search, the run, the summary, writing the JSON):
  ``python -m reach_rl_ros.cli experiment --reward D --punishment 35 --repeats 50 --jobs 1
  --quiet --out <tmp>.json``. Every run's ``summary`` section must be the same in both
  versions (a refactor must not change results); the bench says so, and exits with status 1
  if they differ (after writing its JSON).
* **ROS loop**: each version's own ``bench/bench_ros_loop.py`` (run as it is, so the
  baseline's copy is the one of that commit) for a short fixed number of trials, each run in a
  ROS domain of its own; its JSON gives commands/s in-process, through DDS with each node in
  its own process, and through DDS with all nodes in one process (``reach-rl demo``).

Per metric: the median per version, the ratio candidate / baseline of the medians (time: < 1
is faster; commands/s: > 1 is faster), the per-round paired ratios, and the spread
((max − min) / median). The machine is shared and noisy, hence the interleaving.

    python bench/bench_versions.py --baseline 73bfc05                 # this tree against it
    python bench/bench_versions.py --baseline 73bfc05 --candidate ../wt-other --rounds 3
    python bench/bench_versions.py --baseline HEAD --repeats 2 --engine numpy --skip-ros  # quick

The baseline (and a candidate given as a rev) is materialised with ``git archive`` in a
temporary directory, removed afterwards (the repository's worktree list is not touched).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = "reach_rl_ros.bench_versions/1"
ROS_WAYS = ("dds_separate_processes", "dds_one_process", "in_process")
"""The ways bench_ros_loop.py measures; the first is the headline (the nodes as deployed)."""
ROS_WAY_LABELS = {"dds_separate_processes": "DDS, separate processes",
                  "dds_one_process": "DDS, one process (demo)",
                  "in_process": "in-process (no ROS)"}
DOMAIN_RANGES = (range(0, 102), range(215, 233))
"""ROS_DOMAIN_IDs usable on Linux with the default port mapping. The default, 215-232, stays
clear of the test suite's graphs (a counter from 60) and of the other benches (88-93)."""
PROBE_SECONDS = 1.5
PROBE = """
import sys, time
import rclpy
from rclpy.context import Context
context = Context()
rclpy.init(context=context, domain_id=int(sys.argv[1]))
node = rclpy.create_node("bench_versions_probe", context=context)
time.sleep(float(sys.argv[2]))
others = [n for n, _ in node.get_node_names_and_namespaces() if n != "bench_versions_probe"]
node.destroy_node()
rclpy.shutdown(context=context)
print(len(others))
"""


MIN_ROUNDS_FOR_VERDICT = 3


class BenchError(RuntimeError):
    pass


# ---------------------------------------------------------------- versions and their trees


def _git(*args: str, cwd: Path = ROOT) -> str:
    done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise BenchError(f"git {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout.strip()


def _is_tree(path: Path) -> bool:
    return (path / "reach_rl_ros" / "cli.py").is_file()


def materialise(rev: str, dest: Path) -> dict[str, Any]:
    """Extract ``rev`` of this repository into ``dest`` (git archive | tar)."""
    sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    dest.mkdir(parents=True)
    archive = subprocess.Popen(["git", "archive", "--format=tar", sha], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    untar = subprocess.run(["tar", "-x", "-C", str(dest)], stdin=archive.stdout,
                           capture_output=True)
    assert archive.stdout is not None and archive.stderr is not None
    archive.stdout.close()
    err = archive.stderr.read().decode()
    if archive.wait() != 0 or untar.returncode != 0:
        raise BenchError(f"git archive {sha} | tar: {err}{untar.stderr.decode()}")
    if not _is_tree(dest):
        raise BenchError(f"{rev} ({sha[:10]}) has no reach_rl_ros/cli.py")
    return {"source": "rev", "rev": rev, "commit": sha, "tree": str(dest), "temporary": True}


def describe_directory(path: Path) -> dict[str, Any]:
    """A worktree used as it is (with any uncommitted changes)."""
    path = path.resolve()
    if not _is_tree(path):
        raise BenchError(f"{path} is not a reach_rl_ros tree (no reach_rl_ros/cli.py)")
    info: dict[str, Any] = {"source": "directory", "tree": str(path), "temporary": False}
    try:
        info["commit"] = _git("rev-parse", "HEAD", cwd=path)
        info["uncommitted_changes"] = bool(_git("status", "--porcelain", "--untracked-files=no",
                                                 cwd=path))
    except BenchError:
        info["commit"] = None  # not a git checkout: fine, just not describable
    return info


def resolve(spec: str | None, label: str, scratch: Path) -> dict[str, Any]:
    """None: this tree; an existing directory: that tree; anything else: a git rev."""
    if spec is None:
        return describe_directory(ROOT)
    if Path(spec).is_dir():
        return describe_directory(Path(spec))
    return materialise(spec, scratch / label)


def version_env(tree: Path, domain: int | None = None) -> dict[str, str]:
    """The environment for one version's subprocess: its tree first on PYTHONPATH, with every
    other reach_rl_ros tree removed from it (e.g. the caller's PYTHONPATH=$PWD)."""
    env = dict(os.environ)
    keep = [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
            if p and not (Path(p) / "reach_rl_ros").is_dir()]
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *keep])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    return env


def check_imports(tree: Path) -> str:
    """The package a subprocess of this version imports really is the one in its tree (the
    venv may hold an editable install of another worktree)."""
    done = subprocess.run([sys.executable, "-c",
                           "import reach_rl_ros; print(reach_rl_ros.__file__)"],
                          cwd=tree, env=version_env(tree), capture_output=True, text=True)
    if done.returncode != 0:
        raise BenchError(f"importing reach_rl_ros from {tree}: {done.stderr.strip()}")
    found = Path(done.stdout.strip()).resolve()
    if not found.is_relative_to(tree.resolve()):
        raise BenchError(f"a subprocess for {tree} imported reach_rl_ros from {found}")
    return str(found)


# ---------------------------------------------------------------- ROS domains


def domain_range(base: int) -> range:
    for ids in DOMAIN_RANGES:
        if base in ids:
            return range(base, ids.stop)
    raise ValueError(f"ROS domain {base} is outside {DOMAIN_RANGES}")


def domain_is_free(domain: int) -> bool:
    """No node is seen in the domain (on localhost) within PROBE_SECONDS: nobody else (another
    test session, a stale process) would answer this run's topics."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    done = subprocess.run([sys.executable, "-c", PROBE, str(domain), str(PROBE_SECONDS)],
                          env=env, capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise BenchError(f"probing ROS domain {domain}: {done.stderr.strip()[-2000:]}")
    return int(done.stdout.strip().splitlines()[-1]) == 0


class Domains:
    """Each ROS run its own domain: the next one of the range found empty, cycling."""

    def __init__(self, base: int) -> None:
        self.ids = domain_range(base)
        self.position = 0
        self.used: list[int] = []
        self.busy: list[int] = []

    def take(self) -> int:
        for _ in range(len(self.ids)):
            domain = self.ids[self.position % len(self.ids)]
            self.position += 1
            if domain_is_free(domain):
                self.used.append(domain)
                return domain
            self.busy.append(domain)
        raise BenchError(f"no empty ROS domain in {self.ids.start}..{self.ids.stop - 1}")


# ---------------------------------------------------------------- one measurement each


def _run(args: list[str], tree: Path, env: dict[str, str], timeout: float,
         what: str) -> float:
    started = time.perf_counter()
    try:
        done = subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise BenchError(f"{what} in {tree}: no exit after {timeout:.0f} s") from exc
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        tail = (done.stdout + done.stderr)[-3000:]
        raise BenchError(f"{what} in {tree} exited with {done.returncode}:\n{tail}")
    return seconds


def experiment_args(repeats: int, engine: str | None, sets: list[str], out: Path) -> list[str]:
    args = [sys.executable, "-m", "reach_rl_ros.cli", "experiment", "--reward", "D",
            "--punishment", "35", "--repeats", str(repeats), "--jobs", "1", "--quiet"]
    if engine is not None:
        args += ["--set", f"protocol.engine={engine}"]
    for item in sets:
        args += ["--set", item]
    return [*args, "--out", str(out)]


def run_experiment(tree: Path, args: list[str], out: Path, timeout: float) -> dict[str, Any]:
    seconds = _run(args, tree, version_env(tree), timeout, "the experiment command")
    data = json.loads(out.read_text())
    out.unlink()
    return {"seconds": seconds, "summary": data["summary"], "runs": data["runs"],
            "engines": data.get("timing", {}).get("engines")}


def run_ros_loop(tree: Path, trials: int, domain: int, out: Path,
                 timeout: float, seed: int = 0) -> dict[str, Any]:
    """The version's own bench_ros_loop.py, unmodified; its JSON's per-way rates."""
    script = tree / "bench" / "bench_ros_loop.py"
    if not script.is_file():
        raise BenchError(f"{tree} has no bench/bench_ros_loop.py")
    args = [sys.executable, str(script), "--trials", str(trials), "--domain", str(domain),
            "--seed", str(seed), "--out", str(out)]
    seconds = _run(args, tree, version_env(tree, domain), timeout, "bench_ros_loop.py")
    data = json.loads(out.read_text())
    out.unlink()
    rows = data["results"]
    return {"script_seconds": seconds, "domain": domain, "executor": data.get("executor"),
            "ways": {way: {"commands": rows[way]["commands"],
                           "seconds": rows[way]["seconds"],
                           "commands_per_second": rows[way]["commands_per_second"]}
                     for way in ROS_WAYS}}


# ---------------------------------------------------------------- statistics


def stats(values: list[float]) -> dict[str, Any]:
    median = statistics.median(values)
    return {"values": values, "median": median, "min": min(values), "max": max(values),
            "spread": (max(values) - min(values)) / median if median else float("nan")}


def compare(baseline: list[float], candidate: list[float], higher_is_better: bool
            ) -> dict[str, Any]:
    """Medians per version, the ratio candidate / baseline, the per-round paired ratios, and
    a verdict that only calls a difference when every round (at least three) agrees on it;
    otherwise "within noise"."""
    b, c = stats(baseline), stats(candidate)
    paired = [ci / bi for bi, ci in zip(baseline, candidate, strict=True)]
    better = [(r > 1.0) if higher_is_better else (r < 1.0) for r in paired]
    worse = [(r < 1.0) if higher_is_better else (r > 1.0) for r in paired]
    if len(paired) < MIN_ROUNDS_FOR_VERDICT:
        verdict = f"too few rounds (< {MIN_ROUNDS_FOR_VERDICT})"
    elif all(better):
        verdict = "candidate faster"
    elif all(worse):
        verdict = "candidate slower"
    else:
        verdict = "within noise"
    return {"baseline": b, "candidate": c,
            "ratio_candidate_over_baseline": c["median"] / b["median"],
            "higher_is_better": higher_is_better,
            "paired_ratios": paired, "paired_ratio_median": statistics.median(paired),
            "paired_ratio_min": min(paired), "paired_ratio_max": max(paired),
            "verdict": verdict}


def all_identical(items: list[Any]) -> bool:
    return all(item == items[0] for item in items[1:])


# ---------------------------------------------------------------- the comparison


def measure(versions: dict[str, dict[str, Any]], opts: argparse.Namespace, scratch: Path
            ) -> dict[str, Any]:
    names = ("baseline", "candidate")
    trees = {name: Path(versions[name]["tree"]) for name in names}
    exp: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
    warm_exp: dict[str, list[float]] = {name: [] for name in names}
    warm_rows: list[dict[str, Any]] = []
    ros: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
    warm_ros: dict[str, list[float]] = {name: [] for name in names}
    domains = Domains(opts.domain_base)
    out = scratch / "experiment.json"
    args = experiment_args(opts.repeats, opts.engine, opts.set or [], out)
    timeout = opts.timeout

    def log(text: str) -> None:
        if not opts.quiet:
            print(text, file=sys.stderr, flush=True)

    for rnd in range(-opts.warmups, opts.rounds):
        warm = rnd < 0
        tag = "warm-up" if warm else f"round {rnd + 1}/{opts.rounds}"
        order = names[::-1] if opts.alternate and not warm and rnd % 2 else names
        for name in order:
            row = run_experiment(trees[name], args, out, timeout)
            log(f"{tag}: experiment, {name}: {row['seconds']:.2f} s")
            if warm:
                warm_exp[name].append(row["seconds"])
                warm_rows.append(row)
            else:
                exp[name].append(row)
        if opts.skip_ros:
            continue
        for name in order:
            row = run_ros_loop(trees[name], opts.ros_trials, domains.take(),
                               scratch / "ros_loop.json", timeout, opts.ros_seed)
            rate = row["ways"][ROS_WAYS[0]]["commands_per_second"]
            log(f"{tag}: ROS loop, {name}: {rate:.0f} commands/s ({ROS_WAY_LABELS[ROS_WAYS[0]]})")
            if warm:
                warm_ros[name].append(rate)
            else:
                ros[name].append(row)

    every = warm_rows + exp["baseline"] + exp["candidate"]  # warm-ups included
    summaries_identical = all_identical([r["summary"] for r in every])
    experiment = {
        "command": ["python", *args[1:-1], "<tmp>.json"],
        "repeats": opts.repeats, "engine_option": opts.engine, "set": opts.set or [],
        "engines": {name: exp[name][0]["engines"] for name in names},
        "warmup_seconds": warm_exp,
        "wall_seconds": compare([r["seconds"] for r in exp["baseline"]],
                                [r["seconds"] for r in exp["candidate"]],
                                higher_is_better=False),
        "summaries_identical": summaries_identical,
        "runs_identical": all_identical([r["runs"] for r in every]),
        "compared_runs": len(every),
        "summary": exp["baseline"][0]["summary"],
    }
    if not summaries_identical:
        experiment["summaries"] = {name: exp[name][0]["summary"] for name in names}
    result: dict[str, Any] = {"experiment": experiment, "ros_loop": None}
    if not opts.skip_ros:
        ways = {}
        for way in ROS_WAYS:
            ways[way] = compare(
                [r["ways"][way]["commands_per_second"] for r in ros["baseline"]],
                [r["ways"][way]["commands_per_second"] for r in ros["candidate"]],
                higher_is_better=True)
            ways[way]["commands"] = {name: sorted({r["ways"][way]["commands"]
                                                   for r in ros[name]}) for name in names}
        result["ros_loop"] = {
            "trials": opts.ros_trials, "seed": opts.ros_seed, "domains": domains.used,
            "busy_domains_skipped": domains.busy,
            "executor": {name: ros[name][0]["executor"] for name in names},
            "warmup_commands_per_second": warm_ros, "ways": ways}
    return result


def print_table(data: dict[str, Any]) -> None:
    v = data["versions"]

    def name(info: dict[str, Any]) -> str:
        if info["source"] == "rev":
            return f"{info['rev']} ({info['commit'][:10]}, temporary copy)"
        extra = " + uncommitted changes" if info.get("uncommitted_changes") else ""
        commit = f" ({info['commit'][:10]}{extra})" if info.get("commit") else ""
        return f"{info['tree']}{commit}"

    print(f"baseline:  {name(v['baseline'])}")
    print(f"candidate: {name(v['candidate'])}")
    print(f"{data['rounds']} rounds after {data['warmups']} warm-up(s) each, interleaved; "
          f"load average {data['machine']['loadavg_start'][0]:.1f} -> "
          f"{data['machine']['loadavg_end'][0]:.1f}")
    head = (f"{'metric':44s} {'baseline':>10s} {'candidate':>10s} {'cand/base':>9s} "
            f"{'paired min-max':>15s} {'spread b/c':>12s}  verdict")
    print(head)
    print("-" * len(head))

    def line(label: str, row: dict[str, Any], fmt: str) -> None:
        b, c = row["baseline"], row["candidate"]
        spread = f"{100 * b['spread']:.0f}%/{100 * c['spread']:.0f}%"
        paired = f"{row['paired_ratio_min']:.3f}-{row['paired_ratio_max']:.3f}"
        print(f"{label:44s} {b['median']:>10{fmt}} {c['median']:>10{fmt}} "
              f"{row['ratio_candidate_over_baseline']:>8.3f}x {paired:>15s} {spread:>12s}  "
              f"{row['verdict']}")

    exp = data["experiment"]
    line(f"experiment, whole command (s, {exp['repeats']} repeats)", exp["wall_seconds"], ".2f")
    if data["ros_loop"]:
        for way, row in data["ros_loop"]["ways"].items():
            line(f"ROS loop commands/s, {ROS_WAY_LABELS[way]}", row, ".0f")
    print(f"experiment summaries identical: {'yes' if exp['summaries_identical'] else 'NO'} "
          f"({exp['compared_runs']} runs, warm-ups included); per-trial runs identical: "
          f"{'yes' if exp['runs_identical'] else 'no'}")
    if data["ros_loop"]:
        way = data["ros_loop"]["ways"][ROS_WAYS[0]]["commands"]
        print(f"ROS loop ({data['ros_loop']['trials']} trials), commands through DDS: "
              f"baseline {way['baseline']}, candidate {way['candidate']}")
        if len(set(way["baseline"]) | set(way["candidate"])) > 1:
            print("WARNING: the runs' DDS command counts differ (the same seed gives the same "
                  "trials): a run may have met another graph; see the JSON")
        if data["ros_loop"]["busy_domains_skipped"]:
            print(f"ROS domains in use by others, skipped: "
                  f"{data['ros_loop']['busy_domains_skipped']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", required=True, help="git rev (or a tree directory)")
    parser.add_argument("--candidate", default=None,
                        help="a tree directory (worktree) or a git rev; default: this tree")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--warmups", type=int, default=1,
                        help="warm-up runs of each version before the rounds (not counted)")
    parser.add_argument("--repeats", type=int, default=50, help="the experiment's --repeats")
    parser.add_argument("--engine", choices=("auto", "numpy", "compiled"), default=None,
                        help="pass --set protocol.engine=...; default: the command as it is")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="more --set options for the experiment command (repeatable)")
    parser.add_argument("--alternate", action="store_true",
                        help="candidate first in every second round (A B, B A, ...), against "
                             "a bias of going second")
    parser.add_argument("--ros-trials", dest="ros_trials", type=int, default=3,
                        help="bench_ros_loop.py --trials for each run")
    parser.add_argument("--ros-seed", dest="ros_seed", type=int, default=0,
                        help="bench_ros_loop.py --seed (6: a short first trial, for a quick "
                             "run in wall time at the URDF's pace)")
    parser.add_argument("--skip-ros", dest="skip_ros", action="store_true")
    parser.add_argument("--domain-base", dest="domain_base", type=int, default=215,
                        help="ROS_DOMAIN_ID of the first ROS run; each run takes the next "
                             "empty one up to the end of its range (101 or 232), cycling")
    parser.add_argument("--timeout", type=float, default=600.0, help="per subprocess, s")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument("--out", default=str(ROOT / "bench" / "versions.json"))
    opts = parser.parse_args(argv)
    if opts.rounds < 1 or opts.warmups < 0 or opts.repeats < 1 or opts.ros_trials < 1:
        parser.error("--rounds, --repeats and --ros-trials must be >= 1, --warmups >= 0")
    try:
        domain_range(opts.domain_base)
    except ValueError as exc:
        parser.error(str(exc))

    scratch = Path(tempfile.mkdtemp(prefix="bench_versions_"))
    load_start = os.getloadavg()
    started = time.perf_counter()
    try:
        versions = {"baseline": resolve(opts.baseline, "baseline", scratch),
                    "candidate": resolve(opts.candidate, "candidate", scratch)}
        for info in versions.values():
            info["imports"] = check_imports(Path(info["tree"]))
        measured = measure(versions, opts, scratch)
    except BenchError as exc:
        print(f"bench_versions: {exc}", file=sys.stderr)
        return 2
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    data = {"schema": SCHEMA,
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            "argv": ["bench/bench_versions.py", *(sys.argv[1:] if argv is None else argv)],
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                        "loadavg_start": load_start, "loadavg_end": os.getloadavg()},
            "rounds": opts.rounds, "warmups": opts.warmups,
            "order": "warm-up(s) baseline, candidate; then each round: experiment baseline, "
                     "candidate; ROS loop baseline, candidate"
                     + (" (every second round candidate first)" if opts.alternate else ""),
            "bench_seconds": time.perf_counter() - started,
            "versions": versions, **measured}
    Path(opts.out).write_text(json.dumps(data, indent=1) + "\n")
    print_table(data)
    print(f"wrote {opts.out}")
    return 0 if data["experiment"]["summaries_identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
