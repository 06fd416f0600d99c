"""Shared helpers of the deploy/ checks (run with /usr/bin/python3; docs/deploy.md "Checks").

- the flags a binary really takes, read from its --help output;
- the argv of a command line, systemd-style or Kubernetes-style, split into mpirun's part,
  rig-worker's part and rig-server's part;
- the metric names a PromQL expression reads (for the Grafana dashboard).
"""
from __future__ import annotations

import contextlib
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


class Problems:
    """Collects failures; `report()` prints them and gives the exit status."""

    def __init__(self, name: str):
        self.name = name
        self.items: list[str] = []
        self.notes: list[str] = []

    def fail(self, message: str) -> None:
        self.items.append(message)

    def check(self, condition: bool, message: str) -> bool:
        if not condition:
            self.fail(message)
        return condition

    def note(self, message: str) -> None:
        self.notes.append(message)

    def report(self) -> int:
        for n in self.notes:
            print(f"{self.name}: {n}")
        if self.items:
            for p in self.items:
                print(f"{self.name}: FAIL: {p}", file=sys.stderr)
            print(f"{self.name}: {len(self.items)} problem(s)", file=sys.stderr)
            return 1
        print(f"{self.name}: ok")
        return 0


def build_dir(argv: list[str]) -> Path:
    """--build DIR (the CMake binary dir holding server/, worker/, client/); default build/release."""
    for i, a in enumerate(argv):
        if a == "--build" and i + 1 < len(argv):
            return Path(argv[i + 1]).resolve()
        if a.startswith("--build="):
            return Path(a.split("=", 1)[1]).resolve()
    return REPO / "build" / "release"


def binaries(build: Path) -> dict[str, Path]:
    return {
        "rig-server": build / "server" / "rig-server",
        "rig-import": build / "sandbox" / "rig-import",
        "rig-worker": build / "worker" / "rig-worker",
        "rigctl": build / "client" / "rigctl",
    }


def missing_binaries(b: dict[str, Path], names: tuple[str, ...], problems: "Problems") -> bool:
    """Records each of `names` that is not an executable of the build; True if any is missing."""
    missing = [n for n in names if not os.access(b[n], os.X_OK)]
    for n in missing:
        problems.fail(f"{b[n]} not built (--build DIR)")
    return bool(missing)


def server_worker_mpirun_flags(b: dict[str, Path]) -> dict[str, set[str]]:
    """The flags rig-server, rig-worker and mpirun take, from their --help."""
    return {
        "rig-server": help_flags([str(b["rig-server"]), "--help"]),
        "rig-worker": help_flags([str(b["rig-worker"]), "--help"]),
        "mpirun": mpirun_flags(),
    }


def reap(leftovers, problems: "Problems", who: str, seconds: float = 20) -> None:
    """Waits up to `seconds` for `leftovers()` (lines of ps, pid first) to be empty; records and
    SIGKILLs what is still running then."""
    deadline = time.monotonic() + seconds
    left = leftovers()
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = leftovers()
    if not left:
        print(f"{who}: teardown: ps shows no process of the run")
        return
    problems.fail("processes left running after the teardown:\n  " + "\n  ".join(left))
    for line in left:
        try:
            os.kill(int(line.split()[0]), signal.SIGKILL)
        except (ProcessLookupError, PermissionError, ValueError):
            pass


_FLAG = re.compile(r"(?<![\w-])(--?[A-Za-z][A-Za-z0-9-]*)")


def help_text(command: list[str]) -> str:
    env = dict(os.environ)
    # mpirun refuses even --help as root without these (DESIGN.md).
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    out = subprocess.run(command, capture_output=True, text=True, env=env, timeout=60)
    return out.stdout + out.stderr


def help_flags(command: list[str]) -> set[str]:
    """Every -x / --xyz word in the command's help output."""
    return set(_FLAG.findall(help_text(command)))


def mpirun_flags() -> set[str]:
    return help_flags(["mpirun", "--help", "all"])


def flags_in(argv: list[str]) -> list[str]:
    """The option words of an argv (`--a=b` → `--a`); values and positionals are skipped."""
    out = []
    for a in argv:
        if a.startswith("-") and len(a) > 1 and not re.fullmatch(r"-?\d+(\.\d+)?", a):
            out.append(a.split("=", 1)[0])
    return out


def option_value(argv: list[str], flag: str) -> str | None:
    for i, a in enumerate(argv):
        if a == flag and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return None


def split_pool_command(argv: list[str]) -> tuple[list[str], list[str]] | None:
    """`mpirun OPTS… /path/rig-worker ARGS…` → (mpirun OPTS, rig-worker ARGS), None if no rig-worker."""
    for i, a in enumerate(argv):
        if os.path.basename(a) == "rig-worker":
            return argv[1:i], argv[i + 1 :]
    return None


# ---------------------------------------------------------------------------------------
# PromQL: the metric names an expression selects.

_PROMQL_KEYWORDS = {
    # aggregation operators
    "sum", "min", "max", "avg", "group", "stddev", "stdvar", "count", "count_values",
    "bottomk", "topk", "quantile", "limitk", "limit_ratio",
    # modifiers and binary operators
    "by", "without", "on", "ignoring", "group_left", "group_right", "offset", "bool",
    "and", "or", "unless", "atan2",
    # literals
    "inf", "nan",
}

# Grafana's template variables, replaced by values PromQL accepts.
GRAFANA_SUBSTITUTIONS = [
    (re.compile(r"\$__rate_interval\b|\$\{__rate_interval\}"), "5m"),
    (re.compile(r"\$__interval\b|\$\{__interval\}"), "1m"),
    (re.compile(r"\$__range\b|\$\{__range\}"), "1h"),
    (re.compile(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)(:[a-z]+)?\}?"), ".*"),  # $instance, ${instance:regex}
]


def grafana_to_promql(expr: str) -> str:
    for pattern, value in GRAFANA_SUBSTITUTIONS:
        expr = pattern.sub(value, expr)
    return expr


def promql_metric_names(expr: str) -> set[str]:
    """The metric names an expression reads.

    Strips string literals, label matchers {…}, ranges/subqueries […], the label lists of
    by/without/on/ignoring/group_left/group_right (…), function names (an identifier before
    "("), keywords and numbers; what is left are metric names, and `{__name__="x"}` adds x.
    The names are returned as written: `foo_bucket` stays `foo_bucket` (the caller decides
    which family it belongs to).
    """
    names: set[str] = set()
    e = expr
    # {__name__="x"} / {__name__=~"x|y"}: literal alternatives only.
    for m in re.finditer(r'__name__\s*=~?\s*"([^"]*)"', e):
        for alt in m.group(1).split("|"):
            if re.fullmatch(r"[A-Za-z_:][A-Za-z0-9_:]*", alt):
                names.add(alt)
    e = re.sub(r'"(?:[^"\\]|\\.)*"' + r"|'(?:[^'\\]|\\.)*'" + r"|`[^`]*`", '""', e)
    e = re.sub(r"\{[^{}]*\}", " ", e)
    e = re.sub(r"\[[^\[\]]*\]", " ", e)
    e = re.sub(r"\b(by|without|on|ignoring|group_left|group_right)\s*\([^()]*\)", r" \1 ", e)
    e = re.sub(r"\boffset\s+-?[0-9a-z]+", " ", e)
    e = re.sub(r"@\s*(start|end)\s*\(\s*\)|@\s*[0-9.]+", " ", e)
    for m in re.finditer(r"(?<![\w.:])([A-Za-z_:][A-Za-z0-9_:]*)(\s*\()?", e):
        word, call = m.group(1), m.group(2)
        if call:  # a function or an aggregation: sum(…), rate(…), histogram_quantile(…)
            continue
        if word.lower() in _PROMQL_KEYWORDS:
            continue
        if re.fullmatch(r"0x[0-9a-fA-F]+|[0-9].*", word):
            continue
        names.add(word)
    return names


def grafana_label_values_metric(query: str) -> tuple[str | None, str | None]:
    """`label_values(metric{…}, label)` → (metric expression, label); (None, label) without a metric."""
    m = re.fullmatch(r"\s*label_values\((.*)\)\s*", query, re.S)
    if not m:
        return None, None
    inner = m.group(1)
    depth, cut = 0, -1
    for i, ch in enumerate(inner):
        depth += ch in "({["
        depth -= ch in ")}]"
        if ch == "," and depth == 0:
            cut = i
    if cut < 0:
        return None, inner.strip()
    return inner[:cut].strip(), inner[cut + 1 :].strip()


def dashboard_queries(dashboard: dict) -> list[tuple[str, str]]:
    """(where, PromQL) for every panel target and every query variable of a dashboard."""
    out: list[tuple[str, str]] = []

    def panels(items):
        for p in items or []:
            yield p
            yield from panels(p.get("panels"))  # rows

    for p in panels(dashboard.get("panels")):
        for t in p.get("targets") or []:
            if "expr" in t:
                out.append((f"panel {p.get('id')} '{p.get('title')}' ref {t.get('refId')}", t["expr"]))
    for v in (dashboard.get("templating") or {}).get("list") or []:
        if v.get("type") != "query":
            continue
        q = v.get("query")
        if isinstance(q, dict):
            q = q.get("query")
        if not q:
            continue
        metric, _ = grafana_label_values_metric(q)
        if metric is not None:
            out.append((f"variable '{v.get('name')}'", metric))
        elif not q.strip().startswith("label_values("):
            out.append((f"variable '{v.get('name')}'", q))
    return out


def parse_exposition(text: str) -> tuple[set[str], dict[str, str]]:
    """Prometheus text format → (sample names, family → TYPE)."""
    samples: set[str] = set()
    types: dict[str, str] = {}
    for line in text.splitlines():
        if line.startswith("# TYPE "):
            parts = line.split()
            if len(parts) >= 4:
                types[parts[2]] = parts[3]
        elif line and not line.startswith("#"):
            m = re.match(r"([A-Za-z_:][A-Za-z0-9_:]*)", line)
            if m:
                samples.add(m.group(1))
    return samples, types


HISTOGRAM_SUFFIXES = ("_bucket", "_sum", "_count")


def family_of(name: str, types: dict[str, str]) -> tuple[str, str | None]:
    """(family, suffix) of a sample name: `x_bucket` of a histogram x → (x, "_bucket")."""
    if name in types:
        return name, None
    for suffix in HISTOGRAM_SUFFIXES:
        if name.endswith(suffix) and types.get(name[: -len(suffix)]) in ("histogram", "summary"):
            return name[: -len(suffix)], suffix
    return name, None


def shell_words(text: str) -> list[str]:
    return shlex.split(text, comments=False, posix=True)


@contextlib.contextmanager
def scratch_copy(src: Path | None, prefix: str):
    """A temporary directory holding a copy of `src`'s files (empty without), removed after."""
    d = Path(tempfile.mkdtemp(prefix=prefix))
    try:
        if src is not None:
            for f in src.iterdir():
                shutil.copy2(f, d / f.name)
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def expect_rejected(problems: "Problems", label: str, expect: str, run_check) -> None:
    """A self-test case: `run_check(got)` on a faulty copy must record a problem naming `expect`."""
    got = Problems("self-test")
    run_check(got)
    problems.check(any(expect in item for item in got.items), f"self-test '{label}': not rejected (problems: {got.items})")


def end_run(problems: "Problems", who: str, tmp: str, keep: bool, logs: list[tuple[object, str]]) -> None:
    """After a live check: the logs' tails when it failed, the logs closed, `tmp` kept or removed."""
    for f, what in logs:
        if problems.items:
            f.seek(0)
            tail = f.read()[-3000:]
            if tail:
                print(f"--- {what} (tail) ---\n{tail}", file=sys.stderr)
        f.close()
    if keep:
        print(f"{who}: kept {tmp}")
    else:
        shutil.rmtree(tmp, ignore_errors=True)
