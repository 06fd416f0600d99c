# Prometheus Operator: scrape rig-server's /metrics through its Service's "metrics" port
# (the series: docs/server.md "Metrics"; the dashboard: deploy/grafana/autorig.json).  Many
# Prometheus installs select ServiceMonitors by a label (kube-prometheus-stack: release=<name>):
# add it under metadata.labels.
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: rig-server
  namespace: autorig
  labels:
    app.kubernetes.io/name: rig-server
    app.kubernetes.io/part-of: autorig
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: rig-server
  namespaceSelector:
    matchNames: [autorig]
  endpoints:
    - port: metrics
      path: /metrics
      scheme: http
      interval: 15s
