#include "worker/command.h"

#include <absl/strings/str_cat.h>

namespace autorig::worker {

std::string_view command_name(CommandKind kind) {
  switch (kind) {
    case CommandKind::kStop: return "stop";
    case CommandKind::kLoadModels: return "load_models";
    case CommandKind::kPredict: return "predict";
    case CommandKind::kTrain: return "train";
  }
  return "unknown";
}

std::string encode_command(const Command& command) {
  std::string out;
  out.reserve(1 + command.payload.size());
  out.push_back(static_cast<char>(command.kind));
  out += command.payload;
  return out;
}

absl::StatusOr<Command> decode_command(std::string_view bytes) {
  if (bytes.empty()) return absl::InvalidArgumentError("empty command");
  const auto kind = static_cast<std::uint8_t>(bytes[0]);
  if (kind < static_cast<std::uint8_t>(CommandKind::kStop) ||
      kind > static_cast<std::uint8_t>(CommandKind::kTrain))
    return absl::InvalidArgumentError(absl::StrCat("unknown command kind ", kind));
  return Command{static_cast<CommandKind>(kind), std::string(bytes.substr(1))};
}

void put_bytes(std::string& out, std::string_view bytes) {
  std::uint64_t n = bytes.size();
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((n >> (8 * i)) & 0xff));
  out.append(bytes);
}

absl::StatusOr<std::string_view> get_bytes(std::string_view in, std::size_t* at) {
  if (in.size() < *at || in.size() - *at < 8)
    return absl::OutOfRangeError(absl::StrCat("truncated length at byte ", *at));
  std::uint64_t n = 0;
  for (int i = 0; i < 8; ++i) n |= std::uint64_t{static_cast<unsigned char>(in[*at + i])} << (8 * i);
  *at += 8;
  if (in.size() - *at < n)
    return absl::OutOfRangeError(absl::StrCat("string of ", n, " bytes at byte ", *at, " runs past the end"));
  std::string_view out = in.substr(*at, n);
  *at += n;
  return out;
}

}  // namespace autorig::worker
