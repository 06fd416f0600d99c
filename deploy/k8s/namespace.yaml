# The namespace of autorig's rig-server and worker pool (docs/deploy.md "Kubernetes").
apiVersion: v1
kind: Namespace
metadata:
  name: autorig
  labels:
    app.kubernetes.io/part-of: autorig
