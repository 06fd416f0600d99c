#include "worker/mpi_communicator.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <cstdint>
#include <stdexcept>

namespace autorig::worker {

MpiSession::MpiSession(int* argc, char*** argv) {
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  if (provided < MPI_THREAD_FUNNELED) {
    MPI_Finalize();
    throw std::runtime_error("MPI does not provide MPI_THREAD_FUNNELED");
  }
}

MpiSession::~MpiSession() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

MpiCommunicator::MpiCommunicator(MPI_Comm comm, std::size_t max_piece_elements)
    : comm_(comm), max_piece_(std::clamp<std::size_t>(max_piece_elements, 1, INT32_MAX)) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
}

namespace {

template <typename T>
void allreduce_pieces(std::span<T> data, MPI_Datatype type, MPI_Comm comm, std::size_t piece) {
  for (std::size_t at = 0; at < data.size(); at += piece) {
    const int n = static_cast<int>(std::min(piece, data.size() - at));
    MPI_Allreduce(MPI_IN_PLACE, data.data() + at, n, type, MPI_SUM, comm);
  }
}

void bcast_pieces(void* data, std::size_t count, MPI_Datatype type, std::size_t elem_bytes,
                  int root, MPI_Comm comm, std::size_t piece) {
  auto* bytes = static_cast<char*>(data);
  for (std::size_t at = 0; at < count; at += piece) {
    const int n = static_cast<int>(std::min(piece, count - at));
    MPI_Bcast(bytes + at * elem_bytes, n, type, root, comm);
  }
}

}  // namespace

void MpiCommunicator::allreduce_sum(std::span<float> data) {
  allreduce_pieces(data, MPI_FLOAT, comm_, max_piece_);
}

void MpiCommunicator::allreduce_sum(std::span<double> data) {
  allreduce_pieces(data, MPI_DOUBLE, comm_, max_piece_);
}

void MpiCommunicator::broadcast(std::span<float> data, int root) {
  bcast_pieces(data.data(), data.size(), MPI_FLOAT, sizeof(float), root, comm_, max_piece_);
}

// The size goes first, by a nonblocking broadcast that receivers poll with growing sleeps:
// a pool waiting for work sits here, and a blocking MPI_Bcast busy-polls (Open MPI spins),
// so an idle rank burnt a whole core.  Spinning for the first 200 µs keeps a busy pool's
// latency; after that a new message waits at most 3 ms (an idle rank: ~0.6 % of a core).
void MpiCommunicator::broadcast(std::string& bytes, int root) {
  std::uint64_t n = bytes.size();
  MPI_Request request;
  MPI_Ibcast(&n, 1, MPI_UINT64_T, root, comm_, &request);
  if (rank_ == root) {
    MPI_Wait(&request, MPI_STATUS_IGNORE);
  } else {
    const auto start = std::chrono::steady_clock::now();
    auto nap = std::chrono::microseconds(50);
    for (int done = 0;;) {
      MPI_Test(&request, &done, MPI_STATUS_IGNORE);
      if (done) break;
      if (std::chrono::steady_clock::now() - start < std::chrono::microseconds(200)) continue;
      std::this_thread::sleep_for(nap);
      nap = std::min<std::chrono::microseconds>(nap * 2, std::chrono::milliseconds(3));
    }
  }
  if (rank_ != root) bytes.resize(n);
  bcast_pieces(bytes.data(), n, MPI_BYTE, 1, root, comm_, max_piece_);
}

// Every rank learns every size (Allgather), so all ranks agree on the rounds: in round r,
// rank i contributes bytes [r·piece_per_rank, …) of its string, at most piece_per_rank of
// them, and root's receive buffer of one round stays below the int limit.
std::vector<std::string> MpiCommunicator::gather(const std::string& bytes, int root) {
  const std::uint64_t mine = bytes.size();
  std::vector<std::uint64_t> sizes(static_cast<std::size_t>(size_));
  MPI_Allgather(&mine, 1, MPI_UINT64_T, sizes.data(), 1, MPI_UINT64_T, comm_);

  const std::uint64_t largest = *std::max_element(sizes.begin(), sizes.end());
  const std::uint64_t per_rank = std::max<std::uint64_t>(1, max_piece_ / sizes.size());

  std::vector<std::string> out;
  if (rank_ == root) {
    out.resize(sizes.size());
    for (std::size_t i = 0; i < sizes.size(); ++i) out[i].resize(sizes[i]);
  }
  std::vector<int> counts(sizes.size()), displs(sizes.size());
  std::vector<char> staging;
  // At least one round, so a gather of empty strings is still one collective per rank.
  for (std::uint64_t at = 0; at == 0 || at < largest; at += per_rank) {
    int total = 0;
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      const std::uint64_t left = sizes[i] > at ? sizes[i] - at : 0;
      counts[i] = static_cast<int>(std::min(left, per_rank));
      displs[i] = total;
      total += counts[i];
    }
    const int send_count = counts[static_cast<std::size_t>(rank_)];
    if (rank_ == root) staging.resize(static_cast<std::size_t>(total));
    MPI_Gatherv(send_count > 0 ? bytes.data() + at : nullptr, send_count, MPI_BYTE,
                rank_ == root ? staging.data() : nullptr, counts.data(), displs.data(), MPI_BYTE,
                root, comm_);
    if (rank_ == root) {
      for (std::size_t i = 0; i < sizes.size(); ++i) {
        std::copy_n(staging.data() + displs[i], counts[i], out[i].data() + at);
      }
    }
    if (largest == 0) break;
  }
  return out;
}

void MpiCommunicator::barrier() { MPI_Barrier(comm_); }

}  // namespace autorig::worker
