#!/usr/bin/python3
"""Static check of deploy/Containerfile (label unit; the image is not built here).

Fails when:
- anything is fetched from the network other than Debian packages through apt: a RUN (or a
  repository script a RUN executes, e.g. deploy/install-deps.sh) runs curl, wget, git, pip,
  npm/npx/yarn, gem, cargo, go get/install, conda, scp/rsync, adds an apt source or key;
  ADD names a URL; COPY --from names an image rather than a stage; a FROM is not Debian 12;
  the CMake files the build reads use FetchContent, ExternalProject or file(DOWNLOAD);
- the build stage does not run deploy/install-deps.sh, then `cmake --preset release` and
  `cmake --build --preset release` (ARG defaults resolved);
- the last stage is the build stage (no slim runtime) or installs the toolchain;
- a COPY source is missing from the repository, or a path the runtime stage copies out of the
  build tree is not where the build puts it (checked against the local build tree);
- deploy/container/runtime-packages.sh does not name the packages of the local binaries;
- the ignore file does not keep build/ out of the context; the ssh client config does not parse.
A self-test then feeds faulty copies (curl | sh, ADD https://…, git clone, pip install, no
install-deps.sh, another preset, a one-stage file) and requires each to fail.

usage: check_containerfile.py [--build DIR]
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

CONTAINERFILE = dl.REPO / "deploy" / "Containerfile"
IGNOREFILE = dl.REPO / "deploy" / "Containerfile.dockerignore"

# Commands that fetch from the network (apt-get / apt are the one allowed way).
FORBIDDEN_COMMANDS = {
    "curl", "wget", "git", "pip", "pip3", "pipx", "npm", "npx", "yarn", "pnpm", "gem", "cargo",
    "conda", "mamba", "scp", "rsync", "ftp", "sftp", "aria2c", "svn", "hg", "add-apt-repository",
    "apt-key", "gpg", "nc", "ncat", "socat", "ssh", "ssh-keyscan", "docker", "podman", "skopeo",
}
ALLOWED_BASES = re.compile(r"^(docker\.io/(library/)?)?debian:(12|bookworm)([-.][A-Za-z0-9.-]+)?$")
WRAPPERS = {"sudo", "env", "exec", "nice", "time", "nohup", "command", "builtin", "xargs", "then", "do",
            "else", "elif", "if", "while", "until", "!", "{", "}"}
SEPARATORS = re.compile(r"\|\||&&|;|\||\n|\$\(|`|\(|\)")


def instructions(text: str) -> list[tuple[str, str, int]]:
    """(INSTRUCTION, arguments, line) with continuations joined and comments dropped."""
    out = []
    pending, start = "", 0
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        if not pending and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if pending and line.lstrip().startswith("#"):
            continue
        if not pending:
            start = n
        if line.endswith("\\"):
            pending += line[:-1] + " "  # the shell drops backslash-newline
            continue
        full = pending + line
        pending = ""
        word, _, rest = full.strip().partition(" ")
        out.append((word.upper(), rest.strip(), start))
    return out


def command_words(script: str) -> list[str]:
    """The command name of every simple command in a shell text (a heuristic that errs on the side
    of reporting: words after wrappers such as sudo, env, xargs count as commands)."""
    names = []
    text = re.sub(r"\\\n", " ", script)
    text = re.sub(r"(?m)(^|\s)#.*$", r"\1", text)
    # Array literals (`packages=(git npm)`) name packages, not commands.
    text = re.sub(r"\b[A-Za-z_][A-Za-z0-9_]*\+?=\([^)]*\)", " ", text)
    for piece in SEPARATORS.split(text):
        words = piece.split()
        i = 0
        while i < len(words):
            if words[i] == "command" and i + 1 < len(words) and words[i + 1] in ("-v", "-V"):
                i = len(words)  # `command -v X` looks X up, it does not run it
                break
            w = words[i].strip("'\"")
            if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", w) or w in WRAPPERS or w.startswith('"${') or w.startswith("${"):
                i += 1
                # xargs/env options before the command: -a FILE, -r, -0 …
                while i < len(words) and words[i].startswith("-"):
                    i += 2 if words[i] in ("-a", "-n", "-d", "-I", "-u", "-C") else 1
                continue
            break
        if i < len(words):
            names.append(os.path.basename(words[i].strip("'\"")))
    return names


def network_problems(script: str, where: str, problems: dl.Problems) -> None:
    for name in command_words(script):
        if name in FORBIDDEN_COMMANDS:
            problems.fail(f"{where}: runs `{name}` (network access other than apt)")
    if re.search(r"(?<!\S)-m\s*(pip|ensurepip)\b|easy_install|\bgo\s+(get|install)\b", script):
        problems.fail(f"{where}: installs with pip/go (network access other than apt)")
    if re.search(r"sources\.list|/etc/apt/trusted|keyrings", script):
        problems.fail(f"{where}: changes the apt sources or keys (only Debian's own archive)")
    if re.search(r"\b(https?|ftp)://", re.sub(r"(?m)(^|\s)#.*$", r"\1", script)):
        problems.fail(f"{where}: names a URL")


def resolve_args(text: str, stage_args: dict[str, str]) -> str:
    return re.sub(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)\}?", lambda m: stage_args.get(m.group(1), m.group(0)), text)


def check_file(path: Path, build: Path | None, problems: dl.Problems) -> None:
    text = path.read_text()
    ins = instructions(text)
    global_args: dict[str, str] = {}
    stages: list[dict] = []
    for word, rest, line in ins:
        if word == "ARG":
            name, _, default = rest.partition("=")
            if stages:
                stages[-1]["args"][name.strip()] = default.strip() if default else global_args.get(name.strip(), "")
            else:
                global_args[name.strip()] = default.strip()
        elif word == "FROM":
            parts = rest.split()
            image = resolve_args(parts[0], global_args)
            name = parts[2] if len(parts) >= 3 and parts[1].upper() == "AS" else None
            known = {s["name"] for s in stages if s["name"]}
            if image not in known:
                problems.check(bool(ALLOWED_BASES.match(image)), f"line {line}: FROM {image}: not a Debian 12 image")
            stages.append({"name": name, "image": image, "runs": [], "copies": [], "args": {}, "line": line})
        elif not stages:
            problems.fail(f"line {line}: {word} before FROM")
        elif word == "RUN":
            stages[-1]["runs"].append((resolve_args(rest, stages[-1]["args"]), line))
        elif word in ("COPY", "ADD"):
            stages[-1]["copies"].append((word, resolve_args(rest, stages[-1]["args"]), line))
    if not problems.check(len(stages) >= 1, "no FROM"):
        return
    names = {s["name"] for s in stages if s["name"]}

    for s in stages:
        for run, line in s["runs"]:
            network_problems(run, f"line {line} RUN", problems)
            # Repository scripts a RUN executes are part of the recipe.
            for script in re.findall(r"(?:^|[\s;&|])(?:bash\s+|sh\s+|\./)?((?:deploy|client|tests|tools)/[\w./-]+\.sh)\b", run):
                p = dl.REPO / script
                if problems.check(p.exists(), f"line {line}: RUN runs {script}, which is not in the repository"):
                    network_problems(p.read_text(), script, problems)
        for word, rest, line in s["copies"]:
            opts = re.findall(r"--([a-z-]+)(?:=(\S+))?", rest)
            args = [a for a in rest.split() if not a.startswith("--")]
            if word == "ADD":
                for a in args:
                    problems.check(not re.match(r"(https?|ftp|git)://|git@", a), f"line {line}: ADD {a}: a URL")
                problems.check(not any(o == "checksum" for o, _ in opts), f"line {line}: ADD --checksum fetches")
            frm = dict(opts).get("from")
            if frm is not None:
                problems.check(frm in names, f"line {line}: COPY --from={frm}: not a stage of this file (an image would be pulled)")
            elif len(args) >= 2:
                for src in args[:-1]:
                    if src.startswith("["):
                        continue
                    problems.check(src == "." or (dl.REPO / src).exists() or any(dl.REPO.glob(src)),
                                   f"line {line}: COPY {src}: not in the repository")

    build_stage = stages[0]
    runs = " \n".join(r for r, _ in build_stage["runs"])
    i_deps = runs.find("deploy/install-deps.sh")
    i_conf = runs.find("cmake --preset release")
    i_build = runs.find("cmake --build --preset release")
    problems.check(i_deps >= 0, "the build stage does not run deploy/install-deps.sh")
    problems.check(i_conf >= 0, "the build stage does not run `cmake --preset release`")
    problems.check(i_build >= 0, "the build stage does not run `cmake --build --preset release`")
    if i_deps >= 0 and i_conf >= 0:
        problems.check(i_deps < i_conf < (i_build if i_build >= 0 else 1 << 30),
                       "install-deps.sh, cmake --preset, cmake --build must come in that order")

    if problems.check(len(stages) >= 2, "one stage only: no slim runtime stage"):
        final = stages[-1]
        problems.check(final["image"] != build_stage["image"] or final["image"].endswith("-slim"),
                       f"the runtime stage starts from {final['image']}, like the build")
        final_runs = " ".join(r for r, _ in final["runs"])
        for tool in ("build-essential", "cmake", "ninja-build", "install-deps.sh", "-dev "):
            problems.check(tool not in final_runs + " ", f"the runtime stage installs {tool.strip()}")
        if build is not None:
            # What the runtime stage copies out of build/<preset>/ must be where the build puts it.
            for run, line in build_stage["runs"]:
                for rel in re.findall(r"build/release/([\w./*-]+)", run):
                    found = list(build.glob(rel)) if "*" in rel else [build / rel] if (build / rel).exists() else []
                    problems.check(bool(found), f"line {line}: build/release/{rel} is not built there ({build / rel})")


def check_support_files(build: Path, problems: dl.Problems) -> None:
    ignore = IGNOREFILE.read_text().split() if IGNOREFILE.exists() else []
    problems.check("build" in ignore or "build/" in ignore or "/build" in ignore,
                   f"{IGNOREFILE.name} does not keep build/ out of the build context")
    script = dl.REPO / "deploy" / "container" / "runtime-packages.sh"
    bins = [str(p) for k, p in dl.binaries(build).items()] + [str(build / "worker" / "rig-train")]
    bins = [b for b in bins if os.path.exists(b)]
    if problems.check(bool(bins), f"no binaries under {build} to test runtime-packages.sh on"):
        r = subprocess.run(["bash", str(script), *bins], capture_output=True, text=True, timeout=120)
        pkgs = r.stdout.split()
        problems.check(r.returncode == 0, f"runtime-packages.sh: exit {r.returncode}: {r.stderr.strip()}")
        for want in ("libgrpc++", "libopenmpi", "libprotobuf", "libsqlite3", "libassimp", "libprometheus-cpp-pull"):
            problems.check(any(p.startswith(want) for p in pkgs), f"runtime-packages.sh did not name a {want}* package ({pkgs})")
        problems.note(f"runtime packages of the local build: {len(pkgs)} ({' '.join(pkgs)})")
    ssh_config = dl.REPO / "deploy" / "container" / "ssh_config"
    if shutil.which("ssh"):
        r = subprocess.run(["ssh", "-G", "-F", str(ssh_config), "worker-0"], capture_output=True, text=True, timeout=30)
        problems.check(r.returncode == 0 and "port 2222" in r.stdout,
                       f"ssh -G -F deploy/container/ssh_config: exit {r.returncode} {r.stderr.strip()}")
    sshd = shutil.which("sshd") or ("/usr/sbin/sshd" if os.path.exists("/usr/sbin/sshd") else None)
    if sshd:
        d = Path(tempfile.mkdtemp(prefix="autorig-sshd-"))
        try:
            subprocess.run(["ssh-keygen", "-q", "-t", "ed25519", "-N", "", "-f", str(d / "key")], check=True)
            r = subprocess.run([sshd, "-t", "-f", str(dl.REPO / "deploy" / "container" / "sshd_config"),
                                "-o", f"HostKey={d / 'key'}"], capture_output=True, text=True, timeout=30)
            problems.check(r.returncode == 0, f"sshd -t deploy/container/sshd_config: {r.stderr.strip()}")
        finally:
            shutil.rmtree(d, ignore_errors=True)
    else:
        problems.note("sshd not installed here: deploy/container/sshd_config not parsed by sshd -t")
    # The build itself fetches nothing.
    cmake_files = []
    for root, dirs, files in os.walk(dl.REPO):
        dirs[:] = [d for d in dirs if not (Path(root) == dl.REPO and d in ("build", "out", "var", "runs", ".git"))]
        cmake_files += [Path(root) / f for f in files if f == "CMakeLists.txt" or f.endswith(".cmake")]
    problems.check(len(cmake_files) > 5, f"found only {len(cmake_files)} CMake files")
    for f in cmake_files:
        t = f.read_text(errors="replace")
        for bad in ("FetchContent", "ExternalProject_Add", "file(DOWNLOAD", "file (DOWNLOAD"):
            problems.check(bad not in t, f"{f.relative_to(dl.REPO)}: {bad}: the build would fetch from the network")


def self_test(problems: dl.Problems) -> None:
    original = CONTAINERFILE.read_text()
    cases = [
        ("curl | sh", original.replace("RUN bash deploy/install-deps.sh", "RUN curl -fsSL https://example.org/x.sh | sh && bash deploy/install-deps.sh"), "curl"),
        ("ADD a URL", original.replace("COPY . .", "ADD https://example.org/src.tar.gz /src/\nCOPY . ."), "ADD"),
        ("git clone", original.replace("COPY . .", "RUN git clone https://example.org/autorig.git ."), "git"),
        ("pip install", original.replace("RUN bash deploy/install-deps.sh", "RUN python3 -m pip install pyyaml && bash deploy/install-deps.sh"), "pip"),
        ("sudo wget", original.replace("RUN bash deploy/install-deps.sh", "RUN sudo -E wget -q x && bash deploy/install-deps.sh"), "wget"),
        ("no install-deps.sh", original.replace("RUN bash deploy/install-deps.sh && rm -rf /var/lib/apt/lists/*", "RUN apt-get update"), "install-deps"),
        ("another preset", original.replace("ARG PRESET=release", "ARG PRESET=dev"), "release"),
        ("image from a registry", original.replace("COPY --from=build /out/bin/", "COPY --from=quay.io/x/y:1 /out/bin/"), "not a stage"),
        ("not Debian 12", original.replace("FROM debian:12-slim AS runtime", "FROM ubuntu:24.04 AS runtime"), "Debian 12"),
        ("one stage", original[: original.index("FROM debian:12-slim")], "runtime"),
    ]
    for label, text, expect in cases:
        if text == original:
            problems.fail(f"self-test '{label}': the mutation did not apply (update the self-test)")
            continue
        with dl.scratch_copy(None, "autorig-containerfile-") as d:
            p = d / "Containerfile"
            p.write_text(text)
            dl.expect_rejected(problems, label, expect, lambda got: check_file(p, None, got))
    problems.note(f"self-test: {len(cases)} faulty Containerfiles rejected")


def main() -> int:
    build = dl.build_dir(sys.argv[1:])
    problems = dl.Problems("check_containerfile")
    if problems.check(CONTAINERFILE.exists(), "deploy/Containerfile missing"):
        check_file(CONTAINERFILE, build, problems)
        check_support_files(build, problems)
        self_test(problems)
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
