# The deploy/ checks (docs/deploy.md "Checks"), run with Debian's /usr/bin/python3 (python3-yaml
# for the manifests).  Included from the top-level CMakeLists.txt when the tests are built.
# Each reads the binaries of this build (--build: server/rig-server, worker/rig-worker,
# client/rigctl) for their --help flags.
#   unit:         systemd units (systemd-analyze verify + security), the Containerfile (no
#                 network but apt, install-deps.sh + the release preset), the Kubernetes
#                 manifests, the Grafana dashboard (promtool) — seconds, no network, no cluster
#   integration:  the dashboard's series against a live `rigctl serve` scrape; a pool launched
#                 over two hosts of a hostfile serving a Predict
set(autorig_deploy_checks ${CMAKE_CURRENT_LIST_DIR}/checks)

add_test(NAME deploy_systemd_units
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_systemd.py --build ${CMAKE_BINARY_DIR})
add_test(NAME deploy_containerfile
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_containerfile.py --build ${CMAKE_BINARY_DIR})
add_test(NAME deploy_k8s_manifests
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_k8s.py --build ${CMAKE_BINARY_DIR})
add_test(NAME deploy_grafana_dashboard
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_dashboard.py)
set_tests_properties(deploy_systemd_units deploy_containerfile deploy_k8s_manifests deploy_grafana_dashboard
  PROPERTIES LABELS unit TIMEOUT 120)

add_test(NAME deploy_dashboard_live_metrics
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_live_metrics.py --build ${CMAKE_BINARY_DIR} --ranks 1)
# It starts rig-server and an mpirun pool sized to the cores, like the other integration tests.
set_tests_properties(deploy_dashboard_live_metrics PROPERTIES LABELS integration RUN_SERIAL TRUE TIMEOUT 600)

add_test(NAME deploy_multihost_pool
  COMMAND /usr/bin/python3 ${autorig_deploy_checks}/check_multihost.py --build ${CMAKE_BINARY_DIR})
# Two ranks, one per "host" (an orted each, TCP between them), on this machine's cores.
set_tests_properties(deploy_multihost_pool PROPERTIES LABELS integration RUN_SERIAL TRUE TIMEOUT 600)
