#!/usr/bin/python3
"""Static check of deploy/k8s/ (label unit; no cluster needed):

- every manifest parses (python3-yaml) and every document has apiVersion, kind and
  metadata.name, with a known apiVersion for its kind: v1 Namespace / Service /
  PersistentVolumeClaim, apps/v1 Deployment, kubeflow.org/v2beta1 MPIJob,
  monitoring.coreos.com/v1 ServiceMonitor; all in one namespace; the kustomization lists
  every manifest and `kubectl kustomize` (offline) renders it, when kubectl is installed;
- rig-server's Deployment: selector ⊂ pod labels, one replica with Recreate (one owner of the
  SQLite store), liveness and readiness probes, every probe port a container port: a grpc
  probe the --listen port, an httpGet probe the --metrics port with path /metrics; the
  container ports are the --listen and --metrics ports; --data and the tokens files on
  mounted volumes; volumes defined (a PVC claim that a manifest declares);
- the Service selects those pods, every targetPort resolves to a container port, and the
  ServiceMonitor selects the Service and scrapes a Service port whose target is the
  --metrics port, path /metrics;
- the MPIJob: a Launcher (replicas 1) running `mpirun … rig-worker …`, Workers, slotsPerWorker,
  -np = Worker replicas × slotsPerWorker, slotsPerWorker × --threads-per-rank ≤ the worker
  pods' CPU limit, --server = the Service's DNS name and gRPC port, the --token-file on a
  volume of the worker pods (rank 0 runs there) from the Secret that holds the server's
  --worker-tokens, the worker's sshd port = its readiness port = the port of
  deploy/container/ssh_config, sshAuthMountPath = the home the image's sshd_config uses;
- every flag of every command exists in the binary's --help (rig-server, rig-worker,
  `mpirun --help all`);
- self-test: faulty copies (a probe on the wrong port, an unknown flag, -np not replicas ×
  slots, a ServiceMonitor port the Service lacks, an MPIJob of apiVersion v1) must each fail.

usage: check_k8s.py [--build DIR]
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import deploylib as dl  # noqa: E402

try:
    import yaml
except ImportError:  # python3-yaml (deploy/install-deps.sh)
    print("check_k8s: FAIL: python3-yaml is not installed (apt-get install python3-yaml)", file=sys.stderr)
    sys.exit(1)

K8S_DIR = dl.REPO / "deploy" / "k8s"
API = {
    "Namespace": {"v1"}, "Service": {"v1"}, "PersistentVolumeClaim": {"v1"}, "Secret": {"v1"}, "ConfigMap": {"v1"},
    "Deployment": {"apps/v1"}, "MPIJob": {"kubeflow.org/v2beta1"}, "ServiceMonitor": {"monitoring.coreos.com/v1"},
    "Kustomization": {"kustomize.config.k8s.io/v1beta1"},
}
REQUIRED_KINDS = {"Deployment", "Service", "MPIJob", "ServiceMonitor"}


def load(k8s_dir: Path, problems: dl.Problems) -> list[tuple[str, dict]]:
    docs = []
    for f in sorted(k8s_dir.glob("*.y*ml")):
        try:
            for d in yaml.safe_load_all(f.read_text()):
                if d is not None:
                    docs.append((f.name, d))
        except yaml.YAMLError as e:
            problems.fail(f"{f.name}: {e}")
    return docs


def port_of(address: str | None) -> int | None:
    if not address or ":" not in address:
        return None
    tail = address.rsplit(":", 1)[1]
    return int(tail) if tail.isdigit() else None


def cpu_cores(value) -> float | None:
    if value is None:
        return None
    s = str(value)
    return float(s[:-1]) / 1000 if s.endswith("m") else float(s)


def container_ports(c: dict) -> dict:
    """name → number and number → number of a container's ports."""
    out = {}
    for p in c.get("ports") or []:
        out[p["containerPort"]] = p["containerPort"]
        if p.get("name"):
            out[p["name"]] = p["containerPort"]
    return out


def command_of(c: dict) -> list[str]:
    return [str(x) for x in (c.get("command") or []) + (c.get("args") or [])]


def mounted(path: str | None, c: dict) -> str | None:
    """The volume name whose mount holds path."""
    if not path:
        return None
    best = None
    for m in c.get("volumeMounts") or []:
        mp = m["mountPath"].rstrip("/")
        if path == mp or path.startswith(mp + "/"):
            if best is None or len(mp) > len(best[0]):
                best = (mp, m["name"])
    return best[1] if best else None


def check(k8s_dir: Path, problems: dl.Problems, flags: dict[str, set[str]], run_kubectl: bool = True) -> None:
    docs = load(k8s_dir, problems)
    by_kind: dict[str, list[dict]] = {}
    namespaces = set()
    for fname, d in docs:
        kind, api = d.get("kind"), d.get("apiVersion")
        name = (d.get("metadata") or {}).get("name")
        where = f"{fname}: {kind} {name}"
        if kind == "Kustomization":
            problems.check(api in API["Kustomization"], f"{where}: apiVersion {api}")
            listed = set(d.get("resources") or [])
            files = {f.name for f in k8s_dir.glob("*.y*ml") if f.name != fname}
            problems.check(listed == files, f"{fname}: resources {sorted(listed)} ≠ the manifests {sorted(files)}")
            by_kind.setdefault(kind, []).append(d)
            continue
        if not problems.check(bool(kind and api and name), f"{fname}: a document without apiVersion, kind or metadata.name"):
            continue
        problems.check(kind in API, f"{where}: unexpected kind")
        problems.check(api in API.get(kind, {api}), f"{where}: apiVersion {api}, expected {sorted(API.get(kind, []))}")
        by_kind.setdefault(kind, []).append(d)
        if kind == "Namespace":
            namespaces.add(name)
        else:
            namespaces.add(d["metadata"].get("namespace"))
    problems.check(len(namespaces) == 1 and None not in namespaces, f"the manifests use namespaces {namespaces}")
    for kind in REQUIRED_KINDS:
        problems.check(kind in by_kind, f"no {kind}")
    if not REQUIRED_KINDS <= set(by_kind):
        return

    if run_kubectl and "Kustomization" in by_kind and shutil.which("kubectl"):
        r = subprocess.run(["kubectl", "kustomize", str(k8s_dir)], capture_output=True, text=True, timeout=60)
        if problems.check(r.returncode == 0, f"kubectl kustomize: {r.stderr.strip()[-500:]}"):
            rendered = [d for d in yaml.safe_load_all(r.stdout) if d]
            problems.check(len(rendered) == len([1 for _, d in docs if d.get("kind") != "Kustomization"]),
                           "kubectl kustomize rendered a different number of objects")

    pvcs = {d["metadata"]["name"] for d in by_kind.get("PersistentVolumeClaim", [])}
    secrets_of_server: dict[str, str] = {}
    server_ports: dict = {}
    server_listen = server_metrics = None
    deployment = by_kind["Deployment"][0]
    dw = f"Deployment {deployment['metadata']['name']}"
    spec = deployment.get("spec") or {}
    tpl = spec.get("template") or {}
    pod_labels = (tpl.get("metadata") or {}).get("labels") or {}
    sel = (spec.get("selector") or {}).get("matchLabels") or {}
    problems.check(bool(sel) and all(pod_labels.get(k) == v for k, v in sel.items()), f"{dw}: selector {sel} does not match the pod labels {pod_labels}")
    problems.check(spec.get("replicas") == 1, f"{dw}: replicas must be 1 (one process owns the SQLite data directory)")
    problems.check((spec.get("strategy") or {}).get("type") == "Recreate", f"{dw}: strategy must be Recreate (no two pods on one data directory)")
    pod = tpl.get("spec") or {}
    volumes = {v["name"]: v for v in pod.get("volumes") or []}
    containers = pod.get("containers") or []
    server_c = next((c for c in containers if any(os.path.basename(w) == "rig-server" for w in command_of(c)[:1])), None)
    if problems.check(server_c is not None, f"{dw}: no container runs rig-server"):
        argv = command_of(server_c)
        bad = [f for f in dl.flags_in(argv[1:]) if f not in flags["rig-server"]]
        problems.check(not bad, f"{dw}: rig-server has no flag(s) {bad} (rig-server --help)")
        server_ports = container_ports(server_c)
        server_listen = port_of(dl.option_value(argv, "--listen"))
        server_metrics = port_of(dl.option_value(argv, "--metrics"))
        problems.check(server_listen in server_ports, f"{dw}: --listen port {server_listen} is not a container port {server_ports}")
        problems.check(server_metrics in server_ports, f"{dw}: --metrics port {server_metrics} is not a container port {server_ports}")
        for probe_kind in ("livenessProbe", "readinessProbe"):
            problems.check(probe_kind in server_c, f"{dw}: no {probe_kind}")
        for probe_kind in ("livenessProbe", "readinessProbe", "startupProbe"):
            probe = server_c.get(probe_kind)
            if not probe:
                continue
            if "grpc" in probe:
                port = probe["grpc"].get("port")
                problems.check(isinstance(port, int) and port == server_listen,
                               f"{dw}: {probe_kind} grpc port {port} is not the --listen port {server_listen}")
            elif "httpGet" in probe:
                port = server_ports.get(probe["httpGet"].get("port"))
                problems.check(port == server_metrics and probe["httpGet"].get("path") == "/metrics",
                               f"{dw}: {probe_kind} httpGet {probe['httpGet']} is not /metrics on the --metrics port")
            elif "tcpSocket" in probe:
                port = server_ports.get(probe["tcpSocket"].get("port"))
                problems.check(port in (server_listen, server_metrics), f"{dw}: {probe_kind} tcpSocket port {port} is not served")
            else:
                problems.fail(f"{dw}: {probe_kind} of an unknown kind {sorted(probe)}")
        for m in server_c.get("volumeMounts") or []:
            problems.check(m["name"] in volumes, f"{dw}: volumeMount {m['name']} has no volume")
        for flag in ("--data", "--tokens", "--worker-tokens", "--tls-cert", "--tls-key", "--config"):
            path = dl.option_value(argv, flag)
            if path is None:
                if flag == "--data":
                    problems.fail(f"{dw}: no --data")
                continue
            vol = mounted(path, server_c)
            if problems.check(vol is not None, f"{dw}: {flag} {path} is on no mounted volume"):
                v = volumes.get(vol) or {}
                if flag == "--data":
                    claim = (v.get("persistentVolumeClaim") or {}).get("claimName")
                    problems.check(claim in pvcs, f"{dw}: --data is on volume {vol}, not on a PersistentVolumeClaim of these manifests")
                if "secret" in v:
                    secrets_of_server[flag] = v["secret"]["secretName"]
        if dl.option_value(argv, "--tokens") is None and "--allow-open" not in argv:
            problems.fail(f"{dw}: a non-loopback --listen needs --tokens (+ --worker-tokens) or --allow-open")
        sc = server_c.get("securityContext") or {}
        problems.check(sc.get("allowPrivilegeEscalation") is False, f"{dw}: allowPrivilegeEscalation: false missing")
        problems.check((pod.get("securityContext") or {}).get("runAsNonRoot") is True, f"{dw}: runAsNonRoot: true missing")

    service = next((s for s in by_kind["Service"] if all(((s.get("spec") or {}).get("selector") or {}).get(k) == v for k, v in sel.items())), None)
    svc_ports: dict[str, dict] = {}
    if problems.check(service is not None, f"no Service selects the rig-server pods {sel}"):
        sw = f"Service {service['metadata']['name']}"
        ssel = service["spec"]["selector"]
        problems.check(all(pod_labels.get(k) == v for k, v in ssel.items()), f"{sw}: selector {ssel} does not match the pods")
        for p in service["spec"].get("ports") or []:
            target = p.get("targetPort", p.get("port"))
            resolved = server_ports.get(target)
            problems.check(resolved is not None, f"{sw}: port {p.get('name')} targets {target}, which is no container port")
            svc_ports[p.get("name")] = {"port": p.get("port"), "target": resolved}
        problems.check(any(v["target"] == server_listen for v in svc_ports.values()), f"{sw}: no port reaches the gRPC port")
        problems.check(any(v["target"] == server_metrics for v in svc_ports.values()), f"{sw}: no port reaches the metrics port")

        for sm in by_kind["ServiceMonitor"]:
            mw = f"ServiceMonitor {sm['metadata']['name']}"
            msel = ((sm.get("spec") or {}).get("selector") or {}).get("matchLabels") or {}
            labels = service["metadata"].get("labels") or {}
            problems.check(bool(msel) and all(labels.get(k) == v for k, v in msel.items()),
                           f"{mw}: selector {msel} does not select {sw} (labels {labels})")
            names = ((sm["spec"].get("namespaceSelector") or {}).get("matchNames")) or [sm["metadata"].get("namespace")]
            problems.check(service["metadata"].get("namespace") in names, f"{mw}: namespaceSelector misses {service['metadata'].get('namespace')}")
            eps = sm["spec"].get("endpoints") or []
            problems.check(bool(eps), f"{mw}: no endpoints")
            for ep in eps:
                port = svc_ports.get(ep.get("port"))
                problems.check(port is not None, f"{mw}: endpoint port {ep.get('port')} is not a named port of {sw} {sorted(svc_ports)}")
                if port:
                    problems.check(port["target"] == server_metrics, f"{mw}: endpoint port {ep.get('port')} reaches {port['target']}, not the --metrics port {server_metrics}")
                problems.check(ep.get("path", "/metrics") == "/metrics", f"{mw}: path {ep.get('path')}")

    for job in by_kind["MPIJob"]:
        jw = f"MPIJob {job['metadata']['name']}"
        js = job.get("spec") or {}
        slots = js.get("slotsPerWorker")
        problems.check(isinstance(slots, int) and slots >= 1, f"{jw}: slotsPerWorker {slots}")
        problems.check(js.get("mpiImplementation", "OpenMPI") == "OpenMPI", f"{jw}: mpiImplementation {js.get('mpiImplementation')}: the image has Open MPI")
        specs = js.get("mpiReplicaSpecs") or {}
        launcher, worker = specs.get("Launcher"), specs.get("Worker")
        if not (problems.check(launcher is not None, f"{jw}: no Launcher") and problems.check(worker is not None, f"{jw}: no Worker")):
            continue
        problems.check(launcher.get("replicas", 1) == 1, f"{jw}: Launcher replicas must be 1")
        replicas = worker.get("replicas")
        problems.check(isinstance(replicas, int) and replicas >= 1, f"{jw}: Worker replicas {replicas}")
        lc = ((launcher.get("template") or {}).get("spec") or {}).get("containers") or []
        wpod = (worker.get("template") or {}).get("spec") or {}
        wc = (wpod.get("containers") or [None])[0]
        if not (problems.check(bool(lc), f"{jw}: Launcher has no container") and problems.check(wc is not None, f"{jw}: Worker has no container")):
            continue
        argv = command_of(lc[0])
        problems.check(bool(argv) and os.path.basename(argv[0]) == "mpirun", f"{jw}: the launcher runs {argv[:1]}, not mpirun")
        split = dl.split_pool_command(argv)
        if not problems.check(split is not None, f"{jw}: the launcher's command has no rig-worker: {argv}"):
            continue
        mpi, wargs = split
        bad = [f for f in dl.flags_in(mpi) if f not in flags["mpirun"]]
        problems.check(not bad, f"{jw}: mpirun has no flag(s) {bad} (mpirun --help all)")
        bad = [f for f in dl.flags_in(wargs) if f not in flags["rig-worker"]]
        problems.check(not bad, f"{jw}: rig-worker has no flag(s) {bad} (rig-worker --help)")
        np = dl.option_value(mpi, "-np") or dl.option_value(mpi, "-n") or dl.option_value(mpi, "--np")
        if isinstance(replicas, int) and isinstance(slots, int):
            problems.check(np is not None and np.isdigit() and int(np) == replicas * slots,
                           f"{jw}: mpirun -np {np} ≠ Worker replicas {replicas} × slotsPerWorker {slots}")
        threads = dl.option_value(wargs, "--threads-per-rank")
        limit = cpu_cores(((wc.get("resources") or {}).get("limits") or {}).get("cpu"))
        if problems.check(threads is not None and threads.isdigit(), f"{jw}: set --threads-per-rank (the default counts the node's cores, not the pod's)"):
            problems.check(limit is not None and isinstance(slots, int) and slots * int(threads) <= limit,
                           f"{jw}: slotsPerWorker {slots} × --threads-per-rank {threads} > the worker CPU limit {limit}")
        server = dl.option_value(wargs, "--server") or ""
        host, _, port = server.rpartition(":")
        if service is not None:
            sname, sns = service["metadata"]["name"], service["metadata"].get("namespace")
            problems.check(host in (sname, f"{sname}.{sns}", f"{sname}.{sns}.svc", f"{sname}.{sns}.svc.cluster.local"),
                           f"{jw}: --server {server} is not the Service {sname}.{sns}")
            grpc_port = next((v["port"] for v in svc_ports.values() if v["target"] == server_listen), None)
            problems.check(port.isdigit() and int(port) == grpc_port, f"{jw}: --server port {port} is not the Service's gRPC port {grpc_port}")
        token = dl.option_value(wargs, "--token-file")
        wvolumes = {v["name"]: v for v in wpod.get("volumes") or []}
        if secrets_of_server.get("--worker-tokens"):
            if problems.check(token is not None, f"{jw}: the server wants worker tokens, and rig-worker has no --token-file"):
                vol = mounted(token, wc)
                secret = ((wvolumes.get(vol) or {}).get("secret") or {}).get("secretName")
                problems.check(secret == secrets_of_server["--worker-tokens"],
                               f"{jw}: --token-file {token} is not mounted on the worker pods from Secret {secrets_of_server['--worker-tokens']}")
        cache = dl.option_value(wargs, "--cache-dir")
        problems.check(cache is not None and mounted(cache, wc) is not None, f"{jw}: --cache-dir {cache} is on no volume of the worker pods")
        # sshd of the worker pods (deploy/container/sshd_config) and the launcher's ssh (ssh_config).
        sshd_conf = (dl.REPO / "deploy" / "container" / "sshd_config").read_text()
        ssh_conf = (dl.REPO / "deploy" / "container" / "ssh_config").read_text()
        sshd_port = int(re.search(r"(?m)^Port\s+(\d+)", sshd_conf).group(1))
        ssh_port = int(re.search(r"(?m)^\s*Port\s+(\d+)", ssh_conf).group(1))
        problems.check(sshd_port == ssh_port, f"sshd_config Port {sshd_port} ≠ ssh_config Port {ssh_port}")
        wcmd = command_of(wc)
        problems.check(bool(wcmd) and wcmd[0].endswith("sshd"), f"{jw}: the worker pods run {wcmd[:1]}, not sshd")
        problems.check("/etc/ssh/autorig_sshd_config" in wcmd, f"{jw}: the worker's sshd does not use /etc/ssh/autorig_sshd_config")
        rport = (((wc.get("readinessProbe") or {}).get("tcpSocket")) or {}).get("port")
        problems.check(container_ports(wc).get(rport) == sshd_port, f"{jw}: worker readiness port {rport} is not sshd's {sshd_port}")
        auth = js.get("sshAuthMountPath")
        problems.check(auth is not None and f"{auth}/authorized_keys" in sshd_conf,
                       f"{jw}: sshAuthMountPath {auth} is not where sshd_config reads authorized_keys")
        for c, w in ((lc[0], "Launcher"), (wc, "Worker")):
            problems.check(((c.get("securityContext") or {}).get("allowPrivilegeEscalation")) is False,
                           f"{jw}: {w}: allowPrivilegeEscalation: false missing")

    images = {c.get("image") for _, d in docs for c in _containers(d)}
    problems.check(len(images) == 1, f"the manifests use several images {images}: one image serves all (deploy/Containerfile)")


def _containers(d: dict):
    if d.get("kind") == "Deployment":
        yield from d["spec"]["template"]["spec"].get("containers") or []
    if d.get("kind") == "MPIJob":
        for rs in (d["spec"].get("mpiReplicaSpecs") or {}).values():
            yield from rs["template"]["spec"].get("containers") or []


def self_test(problems: dl.Problems, flags: dict[str, set[str]]) -> None:

    def edit(fname, fn):
        def apply(d: Path):
            p = d / fname
            docs = [x for x in yaml.safe_load_all(p.read_text())]
            fn(docs)
            p.write_text(yaml.safe_dump_all(docs, sort_keys=False))
        return apply

    def server(docs):
        return next(x for x in docs if x and x["kind"] == "Deployment")["spec"]["template"]["spec"]["containers"][0]

    def job(docs):
        return next(x for x in docs if x and x["kind"] == "MPIJob")

    cases = [
        ("probe on the metrics port", edit("rig-server.yaml", lambda docs: server(docs)["readinessProbe"]["grpc"].update(port=9464)), "readinessProbe"),
        ("unknown rig-server flag", edit("rig-server.yaml", lambda docs: server(docs)["args"].extend(["--no-such-flag", "1"])), "--no-such-flag"),
        ("unknown rig-worker flag", edit("rig-worker-mpijob.yaml", lambda docs: job(docs)["spec"]["mpiReplicaSpecs"]["Launcher"]["template"]["spec"]["containers"][0]["args"].append("--worker-threads")), "--worker-threads"),
        ("-np not replicas × slots", edit("rig-worker-mpijob.yaml", lambda docs: job(docs)["spec"].update(slotsPerWorker=3)), "-np"),
        ("ServiceMonitor port", edit("servicemonitor.yaml", lambda docs: docs[0]["spec"]["endpoints"][0].update(port="http-metrics")), "http-metrics"),
        ("MPIJob apiVersion", edit("rig-worker-mpijob.yaml", lambda docs: job(docs).update(apiVersion="kubeflow.org/v1")), "apiVersion"),
    ]
    for label, apply, expect in cases:
        with dl.scratch_copy(K8S_DIR, "autorig-k8s-") as d:
            apply(d)
            dl.expect_rejected(problems, label, expect, lambda got: check(d, got, flags, run_kubectl=False))
    problems.note(f"self-test: {len(cases)} faulty copies rejected")


def main() -> int:
    build = dl.build_dir(sys.argv[1:])
    problems = dl.Problems("check_k8s")
    b = dl.binaries(build)
    if dl.missing_binaries(b, ("rig-server", "rig-worker"), problems):
        return problems.report()
    flags = dl.server_worker_mpirun_flags(b)
    check(K8S_DIR, problems, flags)
    self_test(problems, flags)
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
