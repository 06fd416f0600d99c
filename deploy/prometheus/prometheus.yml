# Prometheus scrape configuration for rig-server (docs/server.md "Metrics").
# rig-server serves /metrics on the address given by --metrics (e.g. 127.0.0.1:9464).
global:
  scrape_interval: 15s
  evaluation_interval: 15s

scrape_configs:
  - job_name: autorig
    metrics_path: /metrics
    scrape_interval: 5s
    static_configs:
      - targets: ["127.0.0.1:9464"]
        labels:
          service: rig-server
