// The value that follows a command-line flag, for every rigctl command's argument loop.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace autorig::client {

// args[i + 1], with i moved onto it; "FLAG needs a value" (FLAG = args[i]) when it is missing.
inline const std::string& flag_value(const std::vector<std::string>& args, std::size_t& i) {
  if (i + 1 >= args.size()) throw std::invalid_argument(args[i] + " needs a value");
  return args[++i];
}

}  // namespace autorig::client
