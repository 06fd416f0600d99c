# rig-server: gRPC services, admission, batching, the SQLite job store, artifacts, metrics.
