// How a training process talks to its peers.  core/ knows only this interface; the MPI
// implementation lives in worker/ (worker/mpi_communicator.h), and tests stand in for it.
//
// Collective calls must be made by every rank in the same order with the same sizes.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace autorig::train {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Element-wise sum over ranks, in place; every rank gets the result.
  virtual void allreduce_sum(std::span<float> data) = 0;
  virtual void allreduce_sum(std::span<double> data) = 0;
  // Copies root's data to every rank (same size everywhere).
  virtual void broadcast(std::span<float> data, int root) = 0;
  // Root's string to every rank (sizes may differ before the call).
  virtual void broadcast(std::string& bytes, int root) = 0;
  // Every rank's string, in rank order, at root; an empty vector on the other ranks.
  virtual std::vector<std::string> gather(const std::string& bytes, int root) = 0;
  virtual void barrier() = 0;
};

// One process, no peers: the collectives are identities.
class SingleProcessCommunicator final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  void allreduce_sum(std::span<float>) override {}
  void allreduce_sum(std::span<double>) override {}
  void broadcast(std::span<float>, int) override {}
  void broadcast(std::string&, int) override {}
  std::vector<std::string> gather(const std::string& bytes, int) override { return {bytes}; }
  void barrier() override {}
};

}  // namespace autorig::train
