// The command protocol from rank 0 to the other ranks of a pool.
//
// Ranks 1..N-1 sit in a loop on Communicator::broadcast(std::string&, 0); rank 0 sends one
// encoded Command per unit of work and every rank then runs the same collectives for it
// (docs/worker.md "Command protocol"):
//
//   kLoadModels  payload = encode_model_blobs(): the checkpoint bytes (or "untrained <name>")
//                of a skeleton and a skin model; every rank builds the same Rigger.
//   kPredict     payload = a serialized autorig.v1.PredictBatch; each rank rigs its share
//                and the results are gathered at rank 0.
//   kTrain       payload = the train job's JSON (train_runner.h); staging and training follow.
//   kStop        no payload; every rank leaves its loop and finalizes MPI.
//
// Wire form: one byte kind, then the payload.  Decoding is strict: an unknown kind or an
// empty message is an error, not a crash.
#pragma once

#include <absl/status/statusor.h>

#include <cstdint>
#include <string>
#include <string_view>

namespace autorig::worker {

enum class CommandKind : std::uint8_t { kStop = 1, kLoadModels = 2, kPredict = 3, kTrain = 4 };

std::string_view command_name(CommandKind kind);

struct Command {
  CommandKind kind = CommandKind::kStop;
  std::string payload;
};

std::string encode_command(const Command& command);
absl::StatusOr<Command> decode_command(std::string_view bytes);

// Length-prefixed strings (u64 little-endian length, then the bytes), for payloads made
// of several byte strings.
void put_bytes(std::string& out, std::string_view bytes);
// Reads one string at `*at` and advances it; OutOfRange when the input is short.
absl::StatusOr<std::string_view> get_bytes(std::string_view in, std::size_t* at);

}  // namespace autorig::worker
