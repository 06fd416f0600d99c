# rig-server: the job store (SQLite on a PersistentVolumeClaim), RigService + WorkerService on
# gRPC port 50051, Prometheus /metrics on 9464 (docs/server.md, docs/deploy.md "Kubernetes").
# The tokens come from a Secret made beforehand (docs/deploy.md):
#   kubectl -n autorig create secret generic autorig-tokens \
#     --from-file=tokens=studio-tokens.txt --from-file=worker-tokens=worker-tokens.txt
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: rig-server-data
  namespace: autorig
  labels:
    app.kubernetes.io/name: rig-server
    app.kubernetes.io/part-of: autorig
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      # Artifacts: uploaded datasets, checkpoints, results (retention_age_ms 30 days by default;
      # max_stored_bytes / retention_bytes cap it, docs/server.md).
      storage: 50Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rig-server
  namespace: autorig
  labels:
    app.kubernetes.io/name: rig-server
    app.kubernetes.io/part-of: autorig
spec:
  # One process owns the data directory (SQLite, artifacts): one replica, and the old pod
  # stops before the new one starts.
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: rig-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: rig-server
        app.kubernetes.io/part-of: autorig
    spec:
      # SIGTERM: NOT_SERVING, drain_timeout_ms 10 s, shutdown_grace_ms 5 s (docs/server.md).
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: rig-server
          image: autorig:0.1.0
          command: [rig-server]
          args:
            - --data
            - /var/lib/autorig
            - --listen
            - 0.0.0.0:50051
            - --metrics
            - 0.0.0.0:9464
            - --tokens
            - /etc/autorig/tokens/tokens
            - --worker-tokens
            - /etc/autorig/tokens/worker-tokens
            - --models-dir
            - /opt/autorig/models
            - --log-level
            - info
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          # grpc.health.v1.Health/Check, service "": SERVING while it runs, NOT_SERVING from
          # the start of shutdown (docs/server.md "Health and reflection").  Kubernetes' gRPC
          # probes speak plaintext: with --tls-cert, probe the metrics port instead
          # (httpGet /metrics on port metrics).
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            # Not measured for a loaded server; bounded by its limits (docs/server.md): call
            # buffers ≤ grpc_memory_bytes (2 GiB), decoded meshes ≤ max_decoded_bytes (512 MiB)
            # per decode thread (decode_threads 2), and rig-import's child ≤ import_memory_bytes
            # (4 GiB of address space) per FBX/DAE/PLY/STL import.  docs/deploy.md "Sizing".
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 6Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: data
              mountPath: /var/lib/autorig
            - name: tokens
              mountPath: /etc/autorig/tokens
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: rig-server-data
        - name: tokens
          secret:
            secretName: autorig-tokens
            defaultMode: 0440
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: rig-server
  namespace: autorig
  labels:
    app.kubernetes.io/name: rig-server
    app.kubernetes.io/part-of: autorig
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rig-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
    - name: metrics
      port: 9464
      targetPort: metrics
      appProtocol: http
