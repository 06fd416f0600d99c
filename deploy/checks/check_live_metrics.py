#!/usr/bin/python3
"""Live check (label integration): every metric the Grafana dashboard queries is one that a
running rig-server really exports.

1. `rigctl synth` writes a small character (GLB) into a temporary directory.
2. `rigctl serve --listen 127.0.0.1:0 --metrics 127.0.0.1:0 --data TMP/var --ranks N --json`
   starts rig-server and `mpirun -np N rig-worker` (TMPDIR=TMP, so the worker cache and Open
   MPI's session files stay in it); the JSON line gives the addresses and pids.
3. `rigctl predict` sends the character once; then /metrics is scraped until the Predict is
   counted.
4. Every PromQL expression of deploy/grafana/autorig.json (panels and query variables) is
   reduced to its metric names (deploylib.promql_metric_names: label matchers, ranges,
   functions, by/without lists stripped).  A name passes when the scrape has samples of that
   name, and a `_bucket`/`_sum`/`_count` name only when its family's TYPE is histogram (or
   summary for _sum/_count).  The check fails listing every name that is not exported.
5. deploy/systemd/rig-worker-pool-stop (rig-worker-pool.service's ExecStop=) is run on the
   pool's mpirun: rank 0 gets SIGTERM and mpirun must exit 0 (rigctl serve logs the pool's
   status; it then starts the pool again).
6. Teardown: SIGTERM to rigctl serve (it stops the server, then the pool); then `ps` must show
   no process of the run (rigctl, rig-server, mpirun, ranks: by pid, session and the temporary
   directory in their command lines).  Peak RSS of the server and the ranks is printed.

usage: check_live_metrics.py [--build DIR] [--ranks N] [--dashboard FILE] [--keep]
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import deploylib as dl  # noqa: E402

DASHBOARD = dl.REPO / "deploy" / "grafana" / "autorig.json"
STOP_HELPER = dl.REPO / "deploy" / "systemd" / "rig-worker-pool-stop"
PREDICT = "autorig.v1.RigService/Predict"


def missing_names(queries: list[tuple[str, str]], samples: set[str], types: dict[str, str]) -> dict[str, list[str]]:
    """name → the queries using it, for every name the scrape does not back."""
    missing: dict[str, list[str]] = {}
    for where, expr in queries:
        for name in dl.promql_metric_names(dl.grafana_to_promql(expr)):
            family, suffix = dl.family_of(name, types)
            ok = name in samples
            if suffix == "_bucket":
                ok = ok and types.get(family) == "histogram"
            elif suffix in ("_sum", "_count"):
                ok = ok and types.get(family) in ("histogram", "summary")
            elif name not in types:
                ok = False  # a sample name that is no family of its own, e.g. x_bucket of a counter
            if not ok:
                missing.setdefault(name, []).append(where)
    return missing


def self_test(samples: set[str], types: dict[str, str], problems: dl.Problems) -> None:
    fake = [("self-test 1", "rate(autorig_not_exported_total[5m])"),
            ("self-test 2", "histogram_quantile(0.5, sum by (le) (rate(autorig_predict_queue_depth_bucket[5m])))"),
            ("self-test 3", 'sum(autorig_predict_queue_depth{instance=~"$instance"})')]
    got = missing_names(fake, samples, types)
    problems.check(set(got) == {"autorig_not_exported_total", "autorig_predict_queue_depth_bucket"},
                   f"self-test: the comparison reported {sorted(got)}")


def scrape(addr: str) -> str:
    with urllib.request.urlopen(f"http://{addr}/metrics", timeout=5) as r:
        return r.read().decode()


def vm_hwm_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(d.name))
    return out


def leftovers(pids: set[int], sid: int, tmp: str) -> list[str]:
    """Lines of `ps` naming a process of this run."""
    r = subprocess.run(["ps", "-eo", "pid=,sid=,stat=,args="], capture_output=True, text=True, timeout=30)
    out = []
    for line in r.stdout.splitlines():
        parts = line.split(None, 3)
        if len(parts) < 4:
            continue
        pid, s, stat, args = int(parts[0]), int(parts[1]), parts[2], parts[3]
        if pid == os.getpid() or "ps -eo" in args or stat.startswith("Z"):
            continue
        if pid in pids or s == sid or tmp in args:
            out.append(line.strip())
    return out


def main() -> int:
    argv = sys.argv[1:]
    build = dl.build_dir(argv)
    ranks = int(dl.option_value(argv, "--ranks") or "1")
    keep = "--keep" in argv
    problems = dl.Problems("check_live_metrics")
    b = dl.binaries(build)
    if dl.missing_binaries(b, ("rigctl", "rig-server", "rig-worker"), problems):
        return problems.report()
    dashboard = Path(dl.option_value(argv, "--dashboard") or DASHBOARD)
    queries = dl.dashboard_queries(json.loads(dashboard.read_text()))
    problems.check(len(queries) > 0, "the dashboard has no PromQL")

    tmp = tempfile.mkdtemp(prefix="autorig-live-metrics-")
    env = dict(os.environ, TMPDIR=tmp)
    env.pop("AUTORIG_SERVER", None)
    env.pop("AUTORIG_TOKEN", None)
    serve_err = open(Path(tmp) / "serve.stderr", "w+")
    info: dict = {}
    pids: set[int] = set()
    state: dict = {"serve": None}

    def exercise() -> None:
        nonlocal info
        r = subprocess.run([str(b["rigctl"]), "synth", "--count", "1", "--out", f"{tmp}/mesh", "--format", "glb",
                            "--cells", "95", "--no-clothing"], capture_output=True, text=True, env=env, timeout=120)
        mesh = Path(tmp) / "mesh" / "1.glb"
        if not problems.check(r.returncode == 0 and mesh.exists(), f"rigctl synth: exit {r.returncode} {r.stderr[-400:]}"):
            return

        serve = state["serve"] = subprocess.Popen([str(b["rigctl"]), "serve", "--listen", "127.0.0.1:0", "--metrics", "127.0.0.1:0",
                                  "--data", f"{tmp}/var", "--ranks", str(ranks), "--json", "--ready-timeout", "120"],
                                 stdout=subprocess.PIPE, stderr=serve_err, text=True, env=env, start_new_session=True)
        pids.add(serve.pid)
        line = serve.stdout.readline()  # printed once the pool is connected (or rigctl gave up)
        try:
            info = json.loads(line)
        except json.JSONDecodeError:
            serve_err.seek(0)
            problems.fail(f"rigctl serve printed no JSON line ({line!r}); stderr: {serve_err.read()[-1500:]}")
            return
        pids.update({int(info["server_pid"]), int(info["mpirun_pid"])})
        rank_pids = children(int(info["mpirun_pid"]))
        pids.update(rank_pids)
        print(f"check_live_metrics: serving {info['server']}, metrics {info['metrics']}, {ranks} rank(s)")

        r = subprocess.run([str(b["rigctl"]), "predict", str(mesh), "--server", info["server"], "--json", "--timeout", "300"],
                           capture_output=True, text=True, env=env, timeout=360)
        if not problems.check(r.returncode == 0, f"rigctl predict: exit {r.returncode}: {r.stderr[-800:]}"):
            return
        answer = json.loads(r.stdout.splitlines()[-1])
        print(f"check_live_metrics: predict ok: batch_size {answer.get('batch_size')}, timings {answer.get('timings')}")

        text, deadline = "", time.monotonic() + 30
        pattern = re.compile(r'^autorig_grpc_requests_total\{[^}]*method="' + re.escape(PREDICT) + r'"[^}]*\}\s+[1-9]', re.M)
        while time.monotonic() < deadline:
            text = scrape(info["metrics"])
            if pattern.search(text) and "autorig_grpc_request_duration_seconds_bucket" in text:
                break
            time.sleep(0.5)
        problems.check(bool(pattern.search(text)), "the Predict is not counted in autorig_grpc_requests_total")
        (Path(tmp) / "metrics.txt").write_text(text)
        samples, types = dl.parse_exposition(text)
        problems.check(re.search(r"^autorig_workers_connected\s+[1-9]", text, re.M) is not None,
                       "autorig_workers_connected is not ≥ 1 while the pool serves")
        self_test(samples, types, problems)
        missing = missing_names(queries, samples, types)
        for name, wheres in sorted(missing.items()):
            why = "no such series in the scrape"
            for suffix in dl.HISTOGRAM_SUFFIXES:
                base = name[: -len(suffix)]
                if name.endswith(suffix) and base in types:
                    why = f"{base} is a {types[base]}, it has no {suffix} series"
            problems.fail(f"{name} is not exported by rig-server ({why}); used by {'; '.join(wheres)}")
        used = sorted({n for _, e in queries for n in dl.promql_metric_names(dl.grafana_to_promql(e))})
        print(f"check_live_metrics: {len(queries)} dashboard queries, {len(used)} names, "
              f"{len(used) - len(missing)} exported (scrape: {len(samples)} sample names, {len(types)} families)")

        hwm = {"rig-server": vm_hwm_mb(int(info["server_pid"]))}
        for i, p in enumerate(rank_pids):
            hwm[f"rank process {i}"] = vm_hwm_mb(p)
        print("check_live_metrics: peak RSS after one predict: " +
              ", ".join(f"{k} {v:.0f} MB" for k, v in hwm.items() if v is not None))

        # rig-worker-pool.service's ExecStop= on a real pool: mpirun must exit 0.
        r = subprocess.run(["sh", str(STOP_HELPER), str(info["mpirun_pid"]), "60"], capture_output=True, text=True, timeout=90)
        problems.check(r.returncode == 0 and "rank 0" in r.stdout,
                       f"rig-worker-pool-stop: exit {r.returncode}: {r.stdout.strip()} {r.stderr.strip()}")
        status, deadline = None, time.monotonic() + 30
        while time.monotonic() < deadline:
            serve_err.seek(0)
            m = re.search(r'event=pool_exited status="([^"]*)"', serve_err.read())
            if m:
                status = m.group(1)
                break
            time.sleep(0.3)
        problems.check(status == "exited 0", f"mpirun after rig-worker-pool-stop: {status!r}, expected 'exited 0'")
        print(f"check_live_metrics: rig-worker-pool-stop: pool {status}")

    try:
        exercise()
    except Exception as e:  # noqa: BLE001 — reported as a failure, after the teardown below
        problems.fail(f"{type(e).__name__}: {e}")
    finally:
        serve = state["serve"]
        if serve is not None:
            # rigctl serve restarts a pool that died; pick up the new mpirun and its ranks.
            for p in children(serve.pid):
                pids.add(p)
                pids.update(children(p))
            if serve.poll() is None:
                serve.send_signal(signal.SIGTERM)
                try:
                    serve.wait(timeout=90)
                except subprocess.TimeoutExpired:
                    problems.fail("rigctl serve did not stop within 90 s of SIGTERM; killing its process group")
                    os.killpg(serve.pid, signal.SIGKILL)
                    serve.wait(timeout=30)
            problems.check(serve.returncode in (0, 128 + signal.SIGTERM), f"rigctl serve exited {serve.returncode}")
            dl.reap(lambda: leftovers(pids, serve.pid, tmp), problems, "check_live_metrics")
        dl.end_run(problems, "check_live_metrics", tmp, keep, [(serve_err, "rigctl serve stderr")])
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
