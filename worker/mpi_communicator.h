// The Communicator of core/train/communicator.h over MPI (OpenMPI 4.1).
//
// MpiSession owns MPI_Init_thread/MPI_Finalize for the process: construct it first in main(),
// before any MpiCommunicator, and let it outlive them.  Only the thread that created the
// session makes MPI calls (MPI_THREAD_FUNNELED): rank 0's gRPC and heartbeat threads never
// touch MPI, they hand work to the main thread.
//
// Counts: MPI takes int counts, so every collective is split into pieces of at most
// kMaxPieceElements; sizes of variable-length strings travel as uint64.  All ranks run the
// same piece loop because every rank knows every size before data moves.
//
// Errors: MPI_ERRORS_ARE_FATAL (the default) — a dead peer ends the whole pool, which is what
// the server's lease timeout expects (the job is requeued on a new pool).
#pragma once

#include "core/train/communicator.h"

#include <mpi.h>

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace autorig::worker {

class MpiSession {
 public:
  MpiSession(int* argc, char*** argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
};

class MpiCommunicator final : public train::Communicator {
 public:
  // Largest element count of one MPI call (tests lower it to exercise the piece loops).
  static constexpr std::size_t kDefaultMaxPieceElements = std::size_t{1} << 30;

  explicit MpiCommunicator(MPI_Comm comm = MPI_COMM_WORLD,
                           std::size_t max_piece_elements = kDefaultMaxPieceElements);

  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void allreduce_sum(std::span<float> data) override;
  void allreduce_sum(std::span<double> data) override;
  void broadcast(std::span<float> data, int root) override;
  void broadcast(std::string& bytes, int root) override;
  std::vector<std::string> gather(const std::string& bytes, int root) override;
  void barrier() override;

 private:
  MPI_Comm comm_;
  int rank_ = 0;
  int size_ = 1;
  std::size_t max_piece_;
};

}  // namespace autorig::worker
