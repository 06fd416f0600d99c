// `rigctl serve [--listen ADDR] [--metrics ADDR] [--data DIR] [--ranks N]`: the embedded
// default — rig-server and an `mpirun -np N rig-worker` pool on this machine as child
// processes, with nothing else to set up.
//
//   --listen ADDR       gRPC address (default 127.0.0.1:50051; port 0 = any free port)
//   --metrics ADDR      Prometheus endpoint (default 127.0.0.1:9464; port 0 = any free port)
//   --data DIR          job store and artifacts (default ./var)
//   --ranks N           MPI ranks of the worker pool (default 2; ranks × threads ≤ cores)
//   --tokens FILE       bearer tokens (rig-server --tokens)
//   --server-bin PATH / --worker-bin PATH   override where the binaries are found
//                       (default: next to rigctl, then the build tree ../server, ../worker)
//   --ready-timeout S   how long to wait for health SERVING (default 60)
//   --json              print {"server", "metrics", "data", "server_pid", "mpirun_pid"} when ready
//
// Starts rig-server, waits for health SERVING, starts the pool, prints the address, then
// runs until SIGINT/SIGTERM: the server is stopped first (it drains, with the workers still
// there to finish in-flight batches), then the pool.  A pool that dies is restarted (a job
// it held is requeued by the server and resumes from its checkpoint); a server that dies
// stops everything with exit status 1.
#pragma once

#include <string>
#include <vector>

namespace autorig::client {

int run_serve(const std::vector<std::string>& args);

}  // namespace autorig::client
