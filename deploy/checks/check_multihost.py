#!/usr/bin/python3
"""A worker pool over two hosts of a hostfile serves a Predict (docs/deploy.md "Several hosts").

1. rig-server alone: --listen 127.0.0.1:0, its ports from --port-file / --metrics-port-file.
2. The pool as docs/deploy.md launches it on a cluster: `mpirun --hostfile HOSTS -np 2
   rig-worker --server ADDR`, HOSTS naming two hosts (127.0.0.2 and 127.0.0.3, one slot each).
   mpirun starts an orted per host through its rsh agent; here that agent is
   deploy/checks/rsh-local, which runs the command on this machine instead of over ssh, so
   each rank is alone on its "host" (OMPI_COMM_WORLD_LOCAL_SIZE 1) and they talk over TCP.
3. Both ranks must report ranks=2 local_ranks=1 in their worker_start lines, the server must count the
   pool's 2 ranks, and `rigctl predict` of a `rigctl synth` character must answer 22 joints.
4. Teardown: the server and mpirun get SIGTERM (then SIGKILL), and `ps` must show no process
   of the run.

  /usr/bin/python3 deploy/checks/check_multihost.py --build build/release [--keep]
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import deploylib as dl  # noqa: E402

RSH_AGENT = Path(__file__).resolve().parent / "rsh-local"
HOSTS = ("127.0.0.2", "127.0.0.3")


def wait_for_file(path: Path, seconds: float) -> str | None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().strip():
            return path.read_text().strip()
        time.sleep(0.1)
    return None


def scrape(port: str) -> str:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=10) as r:
        return r.read().decode()


def gauge(text: str, name: str) -> float | None:
    total, seen = 0.0, False
    for line in text.splitlines():
        if line.startswith(name) and (len(line) == len(name) or line[len(name)] in " {"):
            total += float(line.rsplit(" ", 1)[1])
            seen = True
    return total if seen else None


def leftovers(tmp: str) -> list[str]:
    r = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True)
    return [l.strip() for l in r.stdout.splitlines()[1:] if tmp in l and "ps -eo" not in l]


def stop(p: subprocess.Popen | None, seconds: float) -> None:
    if p is None or p.poll() is not None:
        return
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)


def main() -> int:
    argv = sys.argv[1:]
    build = dl.build_dir(argv)
    keep = "--keep" in argv
    problems = dl.Problems("check_multihost")
    b = dl.binaries(build)
    dl.missing_binaries(b, ("rigctl", "rig-server", "rig-worker"), problems)
    if shutil.which("mpirun") is None:
        problems.fail("mpirun not found (openmpi-bin)")
    if problems.items:
        return problems.report()

    tmp = tempfile.mkdtemp(prefix="autorig-multihost-")
    env = dict(os.environ, TMPDIR=tmp, PMIX_MCA_gds="hash")  # two local daemons: no shared-memory store
    env.pop("AUTORIG_SERVER", None)
    env.pop("AUTORIG_TOKEN", None)
    server = pool = None
    server_err = open(Path(tmp) / "server.stderr", "w+")
    pool_err = open(Path(tmp) / "pool.stderr", "w+")
    try:
        server = subprocess.Popen([str(b["rig-server"]), "--data", f"{tmp}/var", "--listen", "127.0.0.1:0",
                                   "--metrics", "127.0.0.1:0", "--port-file", f"{tmp}/port",
                                   "--metrics-port-file", f"{tmp}/metrics-port"],
                                  stdout=subprocess.DEVNULL, stderr=server_err, env=env, start_new_session=True)
        port = wait_for_file(Path(tmp) / "port", 60)
        metrics_port = wait_for_file(Path(tmp) / "metrics-port", 10)
        if not problems.check(port is not None and metrics_port is not None, "rig-server wrote no port files in 60 s"):
            return 1
        hostfile = Path(tmp) / "hosts"
        hostfile.write_text("".join(f"{h} slots=1\n" for h in HOSTS))
        mpirun = ["mpirun", "--hostfile", str(hostfile), "--mca", "plm_rsh_agent", str(RSH_AGENT), "-np", "2"]
        if os.geteuid() == 0:
            mpirun.insert(1, "--allow-run-as-root")
        pool = subprocess.Popen(mpirun + [str(b["rig-worker"]), "--server", f"127.0.0.1:{port}",
                                          "--cache-dir", f"{tmp}/cache-{{rank}}", "--threads-per-rank", "1"],
                                stdout=pool_err, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        ranks = None
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and pool.poll() is None:
            ranks = gauge(scrape(metrics_port), "autorig_worker_ranks_connected")
            if ranks is not None and ranks >= 2:
                break
            time.sleep(0.5)
        pool_err.seek(0)
        log = pool_err.read()
        if not problems.check(ranks is not None and ranks >= 2,
                              f"the server does not count the pool's 2 ranks within 120 s (autorig_worker_ranks_connected {ranks}); "
                              f"pool output: {log[-1500:]}"):
            return 1
        starts = re.findall(r"event=worker_start .*?ranks=(\d+) local_ranks=(\d+)", log)
        problems.check(starts == [("2", "1")] * 2,
                       f"both ranks' worker_start should say ranks=2 local_ranks=1 (one rank a host): {starts}")
        r = subprocess.run([str(b["rigctl"]), "synth", "--count", "1", "--out", f"{tmp}/mesh", "--format", "glb",
                            "--cells", "95", "--no-clothing"], capture_output=True, text=True, env=env, timeout=120)
        meshes = sorted(Path(f"{tmp}/mesh").glob("*.glb"))
        if not problems.check(r.returncode == 0 and meshes, f"rigctl synth: exit {r.returncode} {r.stderr[-400:]}"):
            return 1
        r = subprocess.run([str(b["rigctl"]), "predict", str(meshes[0]), "--server", f"127.0.0.1:{port}", "--json",
                            "--timeout", "300"], capture_output=True, text=True, env=env, timeout=330)
        if problems.check(r.returncode == 0, f"rigctl predict: exit {r.returncode}: {r.stderr[-800:]}"):
            joints = json.loads(r.stdout.splitlines()[-1]).get("joints", [])
            problems.check(len(joints) == 22, f"the answer has {len(joints)} joints, not 22")
            print(f"check_multihost: a pool of 2 ranks on {', '.join(HOSTS)} answered a Predict with {len(joints)} joints")
    except Exception as e:  # noqa: BLE001 — reported as a failure, after the teardown below
        problems.fail(f"{type(e).__name__}: {e}")
    finally:
        stop(server, 60)
        stop(pool, 60)
        dl.reap(lambda: leftovers(tmp), problems, "check_multihost")
        dl.end_run(problems, "check_multihost", tmp, keep, [(server_err, "rig-server output"), (pool_err, "pool output")])
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
