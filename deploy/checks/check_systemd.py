#!/usr/bin/python3
"""Checks deploy/systemd/ (label unit, seconds):

1. `systemd-analyze verify` of both units is clean (exit 0, no output at all).  verify wants
   every ExecStart=/ExecStop= binary to exist, so it runs on temporary copies in which the
   install paths (/usr/local/bin/rig-server, …) point at the build tree and the EnvironmentFile=
   at the examples of deploy/systemd/.
2. `systemd-analyze security --offline=true` exposure at most 2.0 of 10 for each unit (1.4
   when written), so a hardening line lost later shows.
3. The hardening the deployment relies on: User= (not root), NoNewPrivileges=yes,
   ProtectSystem=strict, ReadWritePaths= holding the data directory (rig-server's --data) or
   the cache directory (rig-worker's --cache-dir) and the State/CacheDirectory= that creates
   it, Restart=on-failure, an EnvironmentFile= whose example is in deploy/systemd/ and defines
   every variable the Exec lines use.
4. Every flag of the expanded command lines (systemd's $VAR / ${VAR} rules, values from the
   example environment files) is one the binary lists in its --help: rig-server, rig-worker,
   and mpirun (`mpirun --help all`).
5. Self-test: copies with a known fault (no NoNewPrivileges=, a misspelt directive, an unknown
   rig-worker flag, a missing binary, ReadWritePaths= not covering --data) must each fail, so
   the check is known to catch them.

usage: check_systemd.py [--build DIR]   (DIR: CMake build dir; default build/release)
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import deploylib as dl  # noqa: E402

SYSTEMD_DIR = dl.REPO / "deploy" / "systemd"
UNITS = ["rig-server.service", "rig-worker-pool.service"]
# Install path → where the check finds the file (resolved per build dir).
def install_map(build: Path, systemd_dir: Path) -> dict[str, str]:
    b = dl.binaries(build)
    return {
        "/usr/local/bin/rig-server": str(b["rig-server"]),
        "/usr/local/bin/rig-worker": str(b["rig-worker"]),
        "/usr/local/lib/autorig/rig-worker-pool-stop": str(systemd_dir / "rig-worker-pool-stop"),
    }

THRESHOLD = {"rig-server.service": 2.0, "rig-worker-pool.service": 2.0}
SYSTEMD_VARS = {"MAINPID"}  # set by systemd itself


def parse_unit(path: Path) -> dict[str, list[tuple[str, str]]]:
    sections: dict[str, list[tuple[str, str]]] = {}
    current = None
    pending = ""
    for raw in path.read_text().splitlines():
        line = pending + raw.strip()
        pending = ""
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
            sections.setdefault(current, [])
            continue
        if "=" in line and current is not None:
            k, v = line.split("=", 1)
            sections[current].append((k.strip(), v.strip()))
    return sections


def values(unit, section, key) -> list[str]:
    return [v for k, v in unit.get(section, []) if k == key]


def parse_env(path: Path) -> dict[str, str]:
    env = {}
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line[0] in "#;" or "=" not in line:
            continue
        k, v = line.split("=", 1)
        v = v.strip()
        if len(v) >= 2 and v[0] == v[-1] and v[0] in "'\"":
            v = v[1:-1]
        env[k.strip()] = v
    return env


def expand(command: str, env: dict[str, str], problems: dl.Problems, where: str) -> list[str]:
    """systemd's rules: a word that is exactly $VAR splits into words; ${VAR} stays one word."""
    command = command.lstrip("@-:+!")
    out: list[str] = []
    for word in dl.shell_words(command):
        m = re.fullmatch(r"\$([A-Za-z_][A-Za-z0-9_]*)", word)
        if m:
            name = m.group(1)
            if name in SYSTEMD_VARS:
                out.append(word)
                continue
            problems.check(name in env, f"{where}: ${name} is not set in the environment file")
            out.extend(env.get(name, "").split())
            continue

        def one(mm):
            name = mm.group(1)
            if name in SYSTEMD_VARS:
                return mm.group(0)
            problems.check(name in env, f"{where}: ${{{name}}} is not set in the environment file")
            return env.get(name, "")

        out.append(re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}", one, word))
    return out


def check_units(systemd_dir: Path, build: Path, problems: dl.Problems, flags: dict[str, set[str]],
                run_security: bool = True) -> None:
    mapping = install_map(build, systemd_dir)
    tmp = Path(tempfile.mkdtemp(prefix="autorig-systemd-"))
    try:
        for name in UNITS:
            path = systemd_dir / name
            if not problems.check(path.exists(), f"{name} missing"):
                continue
            unit = parse_unit(path)
            where = name
            svc = "Service"
            user = values(unit, svc, "User")
            problems.check(bool(user) and user[-1] not in ("root", "0"), f"{where}: User= must name a non-root user")
            problems.check(values(unit, svc, "NoNewPrivileges")[-1:] == ["yes"], f"{where}: NoNewPrivileges=yes missing")
            problems.check(values(unit, svc, "ProtectSystem")[-1:] == ["strict"], f"{where}: ProtectSystem=strict missing")
            problems.check(values(unit, svc, "Restart")[-1:] == ["on-failure"], f"{where}: Restart=on-failure missing")
            problems.check(bool(values(unit, "Install", "WantedBy")), f"{where}: [Install] WantedBy= missing")

            env: dict[str, str] = {}
            env_files = values(unit, svc, "EnvironmentFile")
            if problems.check(bool(env_files), f"{where}: EnvironmentFile= missing"):
                example = systemd_dir / os.path.basename(env_files[-1].lstrip("-"))
                if problems.check(example.exists(), f"{where}: no example {example.name} in deploy/systemd for {env_files[-1]}"):
                    env = parse_env(example)

            starts = values(unit, svc, "ExecStart")
            if not problems.check(len(starts) == 1, f"{where}: expected one ExecStart="):
                continue
            argv = expand(starts[0], env, problems, f"{where} ExecStart")
            rw = " ".join(values(unit, svc, "ReadWritePaths")).split()
            rw = [p.lstrip("-+") for p in rw]

            def writable(path: str | None, what: str, directory_key: str) -> None:
                if not problems.check(path is not None, f"{where}: ExecStart has no {what}"):
                    return
                problems.check(any(path == p or path.startswith(p.rstrip("/") + "/") for p in rw),
                               f"{where}: {what} {path} is not under ReadWritePaths= {rw}")
                base = {"StateDirectory": "/var/lib/", "CacheDirectory": "/var/cache/"}[directory_key]
                made = [base + d for d in " ".join(values(unit, svc, directory_key)).split()]
                problems.check(path in made, f"{where}: {what} {path} is not created by {directory_key}= ({made})")

            if os.path.basename(argv[0]) == "rig-server":
                used = dl.flags_in(argv[1:])
                bad = [f for f in used if f not in flags["rig-server"]]
                problems.check(not bad, f"{where}: rig-server has no flag(s) {bad} (rig-server --help)")
                writable(dl.option_value(argv, "--data"), "--data", "StateDirectory")
                problems.check(dl.option_value(argv, "--metrics") is not None, f"{where}: no --metrics: Prometheus has nothing to scrape")
            elif os.path.basename(argv[0]) == "mpirun":
                split = dl.split_pool_command(argv)
                if problems.check(split is not None, f"{where}: ExecStart runs mpirun without rig-worker"):
                    mpi, worker = split
                    bad = [f for f in dl.flags_in(mpi) if f not in flags["mpirun"]]
                    problems.check(not bad, f"{where}: mpirun has no flag(s) {bad} (mpirun --help all)")
                    np = dl.option_value(mpi, "-np") or dl.option_value(mpi, "-n") or dl.option_value(mpi, "--np")
                    problems.check(np is not None and np.isdigit() and int(np) >= 1, f"{where}: mpirun -np N missing or not a number ({np})")
                    bad = [f for f in dl.flags_in(worker) if f not in flags["rig-worker"]]
                    problems.check(not bad, f"{where}: rig-worker has no flag(s) {bad} (rig-worker --help)")
                    problems.check(dl.option_value(worker, "--server") not in (None, ""), f"{where}: rig-worker --server missing")
                    writable(dl.option_value(worker, "--cache-dir"), "--cache-dir", "CacheDirectory")
            else:
                problems.fail(f"{where}: ExecStart runs {argv[0]}, expected rig-server or mpirun")

            for key in ("ExecStop", "ExecStartPre", "ExecReload"):
                for cmd in values(unit, svc, key):
                    expand(cmd, env, problems, f"{where} {key}")

            # The copy that verify reads: install paths → build tree, EnvironmentFile → example.
            text = path.read_text()
            for src, dst in mapping.items():
                text = text.replace(src, dst)
            if env_files:
                text = text.replace(env_files[-1], str(systemd_dir / os.path.basename(env_files[-1].lstrip("-"))))
            (tmp / name).write_text(text)
            copy = parse_unit(tmp / name)
            for key in ("ExecStart", "ExecStop"):
                for cmd in values(copy, svc, key):
                    for word in expand(cmd, env, dl.Problems("ignored"), ""):
                        if word.startswith("/") and os.path.basename(word).startswith("rig-"):
                            problems.check(os.access(word, os.X_OK), f"{where}: {key} names {word}, which is not an executable file")

        present = [str(tmp / n) for n in UNITS if (tmp / n).exists()]
        if present:
            r = subprocess.run(["systemd-analyze", "verify", *present], capture_output=True, text=True, timeout=120)
            output = (r.stdout + r.stderr).strip()
            problems.check(r.returncode == 0 and not output,
                           f"systemd-analyze verify: exit {r.returncode}: {output or '(no output)'}")
            if run_security:
                for p in present:
                    name = os.path.basename(p)
                    # --threshold is on the 0..100 scale of the 0.0..10.0 shown.
                    r = subprocess.run(["systemd-analyze", "security", "--offline=true",
                                        f"--threshold={round(THRESHOLD[name] * 10)}", p],
                                       capture_output=True, text=True, timeout=120)
                    m = re.search(r"Overall exposure level for \S+: ([0-9.]+)", r.stdout + r.stderr)
                    score = m.group(1) if m else "?"
                    problems.check(r.returncode == 0 and m is not None and float(score) <= THRESHOLD[name],
                                   f"{name}: systemd-analyze security: exposure {score} above {THRESHOLD[name]} "
                                   f"(exit {r.returncode}) {'' if m else (r.stdout + r.stderr)[-300:]}")
                    problems.note(f"{name}: security exposure {score} (threshold {THRESHOLD[name]})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def self_test(build: Path, flags: dict[str, set[str]], problems: dl.Problems) -> None:
    def mutate(file: str, old: str, new: str):
        def apply(d: Path):
            p = d / file
            text = p.read_text()
            if old not in text:
                raise SystemExit(f"self-test: '{old}' not found in {file}: update the self-test")
            p.write_text(text.replace(old, new, 1))
        return apply

    cases = [
        ("NoNewPrivileges removed", mutate("rig-server.service", "NoNewPrivileges=yes\n", ""), "NoNewPrivileges"),
        ("misspelt directive", mutate("rig-worker-pool.service", "ProtectHome=yes", "ProtectHomme=yes"), "verify"),
        ("unknown rig-worker flag", mutate("rig-worker-pool.env", "RIG_WORKER_OPTS=", "RIG_WORKER_OPTS=--no-such-flag 1 "), "--no-such-flag"),
        ("missing binary", mutate("rig-server.service", "ExecStart=/usr/local/bin/rig-server", "ExecStart=/usr/local/bin/rig-serverd"), "verify"),
        ("data dir not writable", mutate("rig-server.service", "ReadWritePaths=/var/lib/autorig", "ReadWritePaths=/var/lib/other"), "ReadWritePaths"),
    ]
    for label, apply, expect in cases:
        with dl.scratch_copy(SYSTEMD_DIR, "autorig-systemd-selftest-") as d:
            apply(d)
            dl.expect_rejected(problems, label, expect,
                               lambda got: check_units(d, build, got, flags, run_security=False))
    problems.note(f"self-test: {len(cases)} faulty copies rejected")


def main() -> int:
    build = dl.build_dir(sys.argv[1:])
    problems = dl.Problems("check_systemd")
    if shutil.which("systemd-analyze") is None:
        problems.fail("systemd-analyze not found (Debian: systemd)")
        return problems.report()
    b = dl.binaries(build)
    if dl.missing_binaries(b, ("rig-server", "rig-worker"), problems):
        return problems.report()
    flags = dl.server_worker_mpirun_flags(b)
    for k, v in flags.items():
        problems.check(len(v) > 3, f"{k} --help gave no flags")
    check_units(SYSTEMD_DIR, build, problems, flags)
    self_test(build, flags, problems)
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
