#!/usr/bin/python3
"""Static check of the Grafana dashboard deploy/grafana/autorig.json (label unit).

- the JSON parses; panels have unique ids, a gridPos inside the 24 columns, a datasource,
  targets with a refId and an expr; every $variable an expression uses is a dashboard
  variable or one of Grafana's own ($__rate_interval, $__interval, $__range);
- the panels the deployment promises are there: request rate (rate of
  autorig_grpc_requests_total), latency quantiles (histogram_quantile over
  autorig_grpc_request_duration_seconds_bucket), queue depth, jobs, worker count, errors
  (code!="OK");
- every histogram_quantile reads a *_bucket series aggregated by (… le …);
- every metric name is documented in docs/server.md "Metrics" (its family for _bucket/_sum/
  _count); the live check (check_live_metrics.py) compares them with a real scrape;
- every expression is valid PromQL: `promtool check rules` on a rules file of them, with
  Grafana's variables replaced by values;
- self-test: the PromQL name extraction on known expressions, and faulty dashboards (a
  missing latency panel, a quantile over a gauge, bad syntax, an undefined variable) must fail.

usage: check_dashboard.py [--dashboard FILE]
"""
from __future__ import annotations

import copy
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import deploylib as dl  # noqa: E402

DASHBOARD = dl.REPO / "deploy" / "grafana" / "autorig.json"
GRAFANA_BUILTINS = {"__rate_interval", "__interval", "__interval_ms", "__range", "__range_s", "__range_ms",
                    "__name", "__org", "__user", "__dashboard", "__from", "__to", "__timeFilter"}

REQUIRED = [
    ("request rate", lambda e, n: "autorig_grpc_requests_total" in n and re.search(r"\b(rate|irate|increase)\(", e)),
    ("latency quantiles", lambda e, n: "autorig_grpc_request_duration_seconds_bucket" in n and "histogram_quantile(" in e),
    ("queue depth", lambda e, n: "autorig_predict_queue_depth" in n),
    ("jobs", lambda e, n: "autorig_jobs" in n),
    ("worker count", lambda e, n: "autorig_workers_connected" in n or "autorig_worker_ranks_connected" in n),
    ("errors", lambda e, n: "autorig_grpc_requests_total" in n and re.search(r'code\s*!=\s*"OK"|code\s*!~', e)),
]

EXTRACTION_CASES = [
    ('histogram_quantile(0.9, sum by (le, method) (rate(foo_seconds_bucket{a="b", c=~"x|y"}[5m])))', {"foo_seconds_bucket"}),
    ("sum(rate(a_total[1m])) / on(instance) group_left(job) b_info", {"a_total", "b_info"}),
    ("count(up == 1) or vector(0)", {"up"}),
    ('{__name__="x_total", job="j"}', {"x_total"}),
    ("rate(x[5m] offset 1h)", {"x"}),
    ('label_replace(foo, "dst", "$1", "src", "(.*)")', {"foo"}),
    ('topk(5, sum by (code) (rate(y{code!~"2.."}[$__rate_interval])))', {"y"}),
    ("max_over_time(z[1h:5m])", {"z"}),
    ("1 - bool_like_metric", {"bool_like_metric"}),
    ("sum without (instance) (m) and on() n unless o", {"m", "n", "o"}),
    ('sum(rate(autorig_predict_batch_size_sum{instance=~"$instance"}[$__rate_interval])) / sum(rate(autorig_predict_batch_size_count[5m]))',
     {"autorig_predict_batch_size_sum", "autorig_predict_batch_size_count"}),
    ("clamp_min(sum(rate(req_total[5m])), 1e-9)", {"req_total"}),
]


def documented_families() -> set[str]:
    text = (dl.REPO / "docs" / "server.md").read_text()
    section = text.split("## Metrics", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"`(autorig_[a-z0-9_]+)`", section))


def doc_family(name: str, documented: set[str]) -> str | None:
    if name in documented:
        return name
    for suffix in dl.HISTOGRAM_SUFFIXES:
        if name.endswith(suffix) and name[: -len(suffix)] in documented:
            return name[: -len(suffix)]
    return None


def histogram_quantile_args(expr: str) -> list[str]:
    out = []
    for m in re.finditer(r"histogram_quantile\s*\(", expr):
        depth, i = 1, m.end()
        while i < len(expr) and depth:
            depth += expr[i] == "("
            depth -= expr[i] == ")"
            i += 1
        out.append(expr[m.end() : i - 1])
    return out


def check_dashboard(dash: dict, problems: dl.Problems, run_promtool: bool = True) -> None:
    for key in ("title", "uid", "schemaVersion", "panels"):
        problems.check(key in dash, f"dashboard has no '{key}'")
    variables = {v.get("name") for v in (dash.get("templating") or {}).get("list") or []}
    problems.check(any(v.get("type") == "datasource" for v in (dash.get("templating") or {}).get("list") or []),
                   "no datasource variable (the dashboard would be bound to one Prometheus uid)")
    ids = []
    for p in dash.get("panels") or []:
        ids.append(p.get("id"))
        where = f"panel {p.get('id')} '{p.get('title')}'"
        g = p.get("gridPos") or {}
        problems.check(all(isinstance(g.get(k), int) for k in "xywh") and g.get("x", 0) + g.get("w", 0) <= 24,
                       f"{where}: gridPos {g} missing or wider than 24 columns")
        problems.check(p.get("type") == "row" or bool(p.get("datasource")), f"{where}: no datasource")
        if p.get("type") != "row":
            problems.check(bool(p.get("targets")), f"{where}: no targets")
        refs = [t.get("refId") for t in p.get("targets") or []]
        problems.check(len(refs) == len(set(refs)) and all(refs), f"{where}: refIds missing or repeated {refs}")
    problems.check(len(ids) == len(set(ids)) and None not in ids, f"panel ids missing or repeated: {ids}")

    queries = dl.dashboard_queries(dash)
    problems.check(len(queries) > 0, "no PromQL expressions")
    documented = documented_families()
    problems.check(len(documented) > 10, f"docs/server.md Metrics lists only {sorted(documented)}")
    all_names: dict[str, list[str]] = {}
    for where, expr in queries:
        for var in re.findall(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)", expr):
            problems.check(var in variables or var in GRAFANA_BUILTINS, f"{where}: ${var} is not a dashboard variable")
        names = dl.promql_metric_names(dl.grafana_to_promql(expr))
        problems.check(bool(names), f"{where}: no metric in '{expr}'")
        for n in names:
            all_names.setdefault(n, []).append(where)
            problems.check(doc_family(n, documented) is not None, f"{where}: {n} is not in docs/server.md \"Metrics\"")
        for arg in histogram_quantile_args(expr):
            inner = dl.promql_metric_names(dl.grafana_to_promql(arg))
            problems.check(inner and all(n.endswith("_bucket") for n in inner),
                           f"{where}: histogram_quantile over {sorted(inner)}, not a *_bucket series")
            agg = re.search(r"\b(sum|max|min|avg)\s*(by\s*\(([^)]*)\))?\s*\(", arg)
            if agg:
                labels = [x.strip() for x in (agg.group(3) or "").split(",")]
                problems.check("le" in labels, f"{where}: histogram_quantile aggregates without keeping le")
    for label, test in REQUIRED:
        problems.check(any(test(e, dl.promql_metric_names(dl.grafana_to_promql(e))) for _, e in queries),
                       f"no panel for {label}")

    if run_promtool:
        promtool = shutil.which("promtool")
        if not problems.check(promtool is not None, "promtool not found (Debian: prometheus, deploy/install-deps.sh)"):
            return
        d = Path(tempfile.mkdtemp(prefix="autorig-promql-"))
        try:
            rules = {"groups": [{"name": "dashboard", "rules": [
                {"record": f"autorig:dashboard_expr_{i}", "expr": dl.grafana_to_promql(e)} for i, (_, e) in enumerate(queries)]}]}
            (d / "rules.json").write_text(json.dumps(rules))  # JSON is YAML
            r = subprocess.run([promtool, "check", "rules", str(d / "rules.json")], capture_output=True, text=True, timeout=60)
            if r.returncode != 0:
                detail = (r.stdout + r.stderr).strip()
                m = re.search(r"dashboard_expr_(\d+)", detail)
                hint = f" ({queries[int(m.group(1))][0]})" if m else ""
                problems.fail(f"promtool check rules{hint}: {detail[-600:]}")
        finally:
            shutil.rmtree(d, ignore_errors=True)
    problems.note(f"{len(queries)} expressions, metric names: {' '.join(sorted(all_names))}")


def self_test(dash: dict, problems: dl.Problems) -> None:
    for expr, want in EXTRACTION_CASES:
        got = dl.promql_metric_names(dl.grafana_to_promql(expr))
        problems.check(got == want, f"self-test: names of '{expr}' = {sorted(got)}, expected {sorted(want)}")

    def without_latency(d):
        d["panels"] = [p for p in d["panels"] if not any("autorig_grpc_request_duration_seconds_bucket" in t.get("expr", "") for t in p.get("targets", []))]

    def quantile_over_gauge(d):
        for p in d["panels"]:
            for t in p.get("targets", []):
                if "histogram_quantile" in t.get("expr", ""):
                    t["expr"] = 'histogram_quantile(0.9, sum by (le) (autorig_predict_queue_depth{instance=~"$instance"}))'
                    return

    def bad_syntax(d):
        d["panels"][0]["targets"][0]["expr"] = "sum(rate(autorig_grpc_requests_total[5m]"

    def undefined_variable(d):
        d["panels"][0]["targets"][0]["expr"] = 'sum(autorig_workers_connected{job=~"$cluster"})'

    def undocumented(d):
        d["panels"][0]["targets"][0]["expr"] = "sum(autorig_no_such_series)"

    for label, mutate, expect in [("no latency panel", without_latency, "latency"),
                                  ("quantile over a gauge", quantile_over_gauge, "not a *_bucket"),
                                  ("bad syntax", bad_syntax, "promtool"),
                                  ("undefined variable", undefined_variable, "$cluster"),
                                  ("undocumented series", undocumented, "autorig_no_such_series")]:
        d = copy.deepcopy(dash)
        mutate(d)
        got = dl.Problems("self-test")
        check_dashboard(d, got, run_promtool=(expect == "promtool"))
        problems.check(any(expect in item for item in got.items), f"self-test '{label}': not rejected ({got.items})")
    problems.note(f"self-test: {len(EXTRACTION_CASES)} extraction cases, 5 faulty dashboards rejected")


def main() -> int:
    path = DASHBOARD
    if "--dashboard" in sys.argv:
        path = Path(sys.argv[sys.argv.index("--dashboard") + 1])
    problems = dl.Problems("check_dashboard")
    try:
        dash = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        problems.fail(f"{path}: {e}")
        return problems.report()
    check_dashboard(dash, problems)
    self_test(dash, problems)
    return problems.report()


if __name__ == "__main__":
    sys.exit(main())
