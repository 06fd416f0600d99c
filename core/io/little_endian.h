// Little-endian integers appended to a byte string (zip headers, npy headers, pickles).
#pragma once

#include <cstdint>
#include <string>

namespace autorig::io {

inline void put16(std::string& s, std::uint32_t v) {
  s.push_back(static_cast<char>(v & 0xFF));
  s.push_back(static_cast<char>((v >> 8) & 0xFF));
}

inline void put32(std::string& s, std::uint32_t v) {
  put16(s, v & 0xFFFF);
  put16(s, v >> 16);
}

}  // namespace autorig::io
