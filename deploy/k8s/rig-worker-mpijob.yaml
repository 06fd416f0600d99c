# A rig-worker pool as a Kubeflow MPIJob (MPI Operator v2, docs/deploy.md "Kubernetes"):
# the launcher runs `mpirun -np 4 rig-worker --server rig-server…`, which starts
# slotsPerWorker = 2 ranks on each of the 2 worker pods over ssh (sshd on 2222, as the
# unprivileged user, deploy/container/sshd_config); rank 0 holds the pool's one connection
# to rig-server's WorkerService, every rank computes (docs/worker.md).
#
# Keep -np = Worker replicas × slotsPerWorker, and slotsPerWorker × --threads-per-rank ≤ the
# worker pod's CPU limit (DESIGN.md: ranks × threads ≤ cores; rig-worker's default counts
# the node's cores, not the pod's, so the flag is set here).  More pools = more MPIJobs; one
# pool runs one piece of work at a time (a predict batch split over its ranks, or a
# data-parallel training job), docs/deploy.md "Sizing".
apiVersion: kubeflow.org/v2beta1
kind: MPIJob
metadata:
  name: rig-worker-pool
  namespace: autorig
  labels:
    app.kubernetes.io/name: rig-worker-pool
    app.kubernetes.io/part-of: autorig
spec:
  slotsPerWorker: 2
  mpiImplementation: OpenMPI
  # The job's ssh key Secret is mounted here (id_rsa, id_rsa.pub, authorized_keys).
  sshAuthMountPath: /home/autorig/.ssh
  runPolicy:
    # A pool is long-running: a rank that dies ends mpirun (the server requeues its job,
    # which resumes from its last checkpoint), and the launcher is started again.
    backoffLimit: 100
    cleanPodPolicy: Running
  mpiReplicaSpecs:
    Launcher:
      replicas: 1
      restartPolicy: OnFailure
      template:
        metadata:
          labels:
            app.kubernetes.io/name: rig-worker-pool
            app.kubernetes.io/component: launcher
        spec:
          securityContext:
            runAsNonRoot: true
            runAsUser: 1000
            runAsGroup: 1000
            seccompProfile:
              type: RuntimeDefault
          containers:
            - name: launcher
              image: autorig:0.1.0
              command: [mpirun]
              args:
                - -np
                - "4"
                - --bind-to
                - none
                - /usr/local/bin/rig-worker
                - --server
                - rig-server.autorig.svc.cluster.local:50051
                - --token-file
                - /etc/autorig/tokens/worker-tokens
                - --threads-per-rank
                - "1"
                - --cache-dir
                - /var/cache/autorig-worker
                - --models-dir
                - /opt/autorig/models
                - --log-level
                - info
              resources:
                requests:
                  cpu: 100m
                  memory: 128Mi
                limits:
                  memory: 512Mi
              securityContext:
                allowPrivilegeEscalation: false
                capabilities:
                  drop: [ALL]
    Worker:
      replicas: 2
      template:
        metadata:
          labels:
            app.kubernetes.io/name: rig-worker-pool
            app.kubernetes.io/component: worker
        spec:
          securityContext:
            runAsNonRoot: true
            runAsUser: 1000
            runAsGroup: 1000
            fsGroup: 1000
            seccompProfile:
              type: RuntimeDefault
          containers:
            - name: worker
              image: autorig:0.1.0
              command: [/usr/sbin/sshd]
              args: [-De, -f, /etc/ssh/autorig_sshd_config]
              ports:
                - name: ssh
                  containerPort: 2222
              readinessProbe:
                tcpSocket:
                  port: 2222
                initialDelaySeconds: 2
                periodSeconds: 5
              resources:
                # 2 ranks × 1 thread.  Memory not measured under load: training keeps its
                # data in memory (all 195 VALID avatars: 855 MB peak RSS, docs/training.md),
                # per rank; docs/deploy.md "Sizing".
                requests:
                  cpu: "2"
                  memory: 4Gi
                limits:
                  cpu: "2"
                  memory: 4Gi
              securityContext:
                allowPrivilegeEscalation: false
                capabilities:
                  drop: [ALL]
              volumeMounts:
                # Rank 0 runs on a worker pod and reads --token-file there.
                - name: tokens
                  mountPath: /etc/autorig/tokens
                  readOnly: true
                - name: cache
                  mountPath: /var/cache/autorig-worker
          volumes:
            - name: tokens
              secret:
                secretName: autorig-tokens
                defaultMode: 0440
                items:
                  - key: worker-tokens
                    path: worker-tokens
            - name: cache
              emptyDir:
                # Fetched artifacts and unpacked datasets (--max-dataset-bytes 8 GiB by default).
                sizeLimit: 20Gi
