# kubectl apply -k deploy/k8s  (needs the MPI Operator v2 and the Prometheus Operator CRDs;
# the Secret autorig-tokens first: docs/deploy.md "Kubernetes").  Point the image at your
# registry with `kustomize edit set image autorig=REGISTRY/autorig:TAG`.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - namespace.yaml
  - rig-server.yaml
  - servicemonitor.yaml
  - rig-worker-mpijob.yaml
