// MpiCommunicator under `mpirun -np 2` (label mpi): every collective, with the default piece
// size and with a tiny one that forces the piece loops.  Every rank runs every test; a
// failure on any rank fails the mpirun exit code.
#include "worker/mpi_communicator.h"

#include <gtest/gtest.h>

#include <chrono>
#include <ctime>
#include <thread>

#include <cstdio>
#include <numeric>
#include <string>
#include <vector>

namespace autorig::worker {
namespace {

class MpiCommunicatorTest : public ::testing::TestWithParam<std::size_t> {
 protected:
  MpiCommunicator comm{MPI_COMM_WORLD, GetParam()};
};

TEST_P(MpiCommunicatorTest, RankAndSize) {
  int world = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &world);
  EXPECT_EQ(comm.size(), world);
  EXPECT_GE(comm.size(), 2) << "run under mpirun -np 2 or more";
  EXPECT_GE(comm.rank(), 0);
  EXPECT_LT(comm.rank(), comm.size());
}

TEST_P(MpiCommunicatorTest, AllreduceFloatSumsInPlace) {
  const int r = comm.rank(), n = comm.size();
  std::vector<float> data(10);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<float>((r + 1) * 100 + i);
  comm.allreduce_sum(data);
  const float rank_sum = static_cast<float>(n * (n + 1) / 2);  // Σ (r + 1)
  for (std::size_t i = 0; i < data.size(); ++i) {
    EXPECT_EQ(data[i], rank_sum * 100 + static_cast<float>(n * i)) << i;
  }
}

TEST_P(MpiCommunicatorTest, AllreduceDoubleSumsInPlace) {
  const int r = comm.rank(), n = comm.size();
  std::vector<double> data = {0.5 * r, 1.0, -2.0 * (r + 1), 1e-9 * r, 7.0};
  comm.allreduce_sum(data);
  const double ranks = n * (n - 1) / 2.0;  // Σ r
  EXPECT_DOUBLE_EQ(data[0], 0.5 * ranks);
  EXPECT_DOUBLE_EQ(data[1], n);
  EXPECT_DOUBLE_EQ(data[2], -2.0 * (ranks + n));
  EXPECT_DOUBLE_EQ(data[3], 1e-9 * ranks);
  EXPECT_DOUBLE_EQ(data[4], 7.0 * n);
}

TEST_P(MpiCommunicatorTest, AllreduceOfNothingIsANoOp) {
  std::vector<float> none;
  comm.allreduce_sum(std::span<float>(none));
  EXPECT_TRUE(none.empty());
}

TEST_P(MpiCommunicatorTest, BroadcastFloatsFromEveryRoot) {
  for (int root = 0; root < comm.size(); ++root) {
    std::vector<float> data(7, -1.0f);
    if (comm.rank() == root) std::iota(data.begin(), data.end(), static_cast<float>(root * 10));
    comm.broadcast(data, root);
    for (std::size_t i = 0; i < data.size(); ++i) {
      EXPECT_EQ(data[i], static_cast<float>(root * 10 + i)) << "root " << root << " i " << i;
    }
  }
}

TEST_P(MpiCommunicatorTest, BroadcastStringResizesReceivers) {
  for (int root = 0; root < comm.size(); ++root) {
    // Receivers start with a longer string than the root's, and with binary bytes.
    std::string bytes = comm.rank() == root ? std::string("cmd\0predict", 11)
                                            : std::string(50, 'x');
    comm.broadcast(bytes, root);
    EXPECT_EQ(bytes, std::string("cmd\0predict", 11)) << "root " << root;
  }
  std::string empty = comm.rank() == 0 ? "" : "stale";
  comm.broadcast(empty, 0);
  EXPECT_EQ(empty, "");
}

// A rank waiting for the next message (a pool with no work) sleeps instead of spinning: over
// 600 ms of waiting its thread used under 150 ms of CPU (a spinning MPI_Bcast uses ~600).
TEST_P(MpiCommunicatorTest, AWaitingReceiverDoesNotSpin) {
  std::string message = "work";
  timespec before{}, after{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &before);
  if (comm.rank() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(600));
  comm.broadcast(message, 0);
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &after);
  const double cpu = static_cast<double>(after.tv_sec - before.tv_sec) + 1e-9 * static_cast<double>(after.tv_nsec - before.tv_nsec);
  EXPECT_EQ(message, "work");
  if (comm.rank() != 0) {
    EXPECT_LT(cpu, 0.15) << "rank " << comm.rank() << " spun while waiting";
  }
}

TEST_P(MpiCommunicatorTest, GatherVariableSizesInRankOrder) {
  // Rank r sends r·5 bytes of letter 'a'+r (rank 0 sends nothing).
  const auto payload = [](int r) {
    return std::string(static_cast<std::size_t>(r) * 5, static_cast<char>('a' + r));
  };
  for (int root = 0; root < comm.size(); ++root) {
    const std::vector<std::string> got = comm.gather(payload(comm.rank()), root);
    if (comm.rank() == root) {
      ASSERT_EQ(got.size(), static_cast<std::size_t>(comm.size()));
      for (int r = 0; r < comm.size(); ++r) EXPECT_EQ(got[r], payload(r)) << "rank " << r;
    } else {
      EXPECT_TRUE(got.empty());
    }
  }
}

TEST_P(MpiCommunicatorTest, GatherOfEmptyStrings) {
  const std::vector<std::string> got = comm.gather("", 0);
  if (comm.rank() == 0) {
    ASSERT_EQ(got.size(), static_cast<std::size_t>(comm.size()));
    for (const std::string& s : got) EXPECT_TRUE(s.empty());
  }
}

TEST_P(MpiCommunicatorTest, BarrierThenCollectivesStillAgree) {
  comm.barrier();
  std::vector<float> one = {1.0f};
  comm.allreduce_sum(one);
  EXPECT_EQ(one[0], static_cast<float>(comm.size()));
}

// 1 << 30: one MPI call per collective; 3: many pieces (strings of 11 bytes → 4 pieces,
// gathers of 5 bytes per rank in rounds of 1 byte per rank).
INSTANTIATE_TEST_SUITE_P(PieceSizes, MpiCommunicatorTest,
                         ::testing::Values(MpiCommunicator::kDefaultMaxPieceElements,
                                           std::size_t{3}));

}  // namespace

class FailurePrinter final : public ::testing::EmptyTestEventListener {
 public:
  explicit FailurePrinter(int rank) : rank_(rank) {}
  void OnTestPartResult(const ::testing::TestPartResult& result) override {
    if (!result.failed()) return;
    std::fprintf(stderr, "[rank %d] %s:%d: Failure\n%s\n", rank_,
                 result.file_name() ? result.file_name() : "?", result.line_number(),
                 result.message());
  }

 private:
  int rank_;
};

}  // namespace autorig::worker

int main(int argc, char** argv) {
  autorig::worker::MpiSession mpi(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  // Rank 0 prints the progress; the other ranks print only their failures.
  if (rank != 0) {
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
    listeners.Append(new autorig::worker::FailurePrinter(rank));
  }
  return RUN_ALL_TESTS();
}
