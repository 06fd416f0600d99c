#include "server/auth.h"

#include <absl/strings/str_cat.h>
#include <grpcpp/server_context.h>
#include <openssl/crypto.h>

#include <cctype>
#include <fstream>
#include <sstream>

namespace autorig::server {
namespace {

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

bool starts_with_ignore_case(std::string_view s, std::string_view prefix) {
  if (s.size() < prefix.size()) return false;
  for (std::size_t i = 0; i < prefix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[i])) != std::tolower(static_cast<unsigned char>(prefix[i]))) return false;
  return true;
}

}  // namespace

absl::StatusOr<TokenSet> TokenSet::from_text(std::string_view text) {
  TokenSet set;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = trim(text.substr(start, end - start));
    start = end + 1;
    if (line.empty() || line.front() == '#') continue;
    if (line.find_first_of(" \t") != std::string_view::npos)
      return absl::InvalidArgumentError("tokens file: a token contains whitespace");
    set.tokens_.emplace_back(line);
  }
  return set;
}

absl::StatusOr<TokenSet> TokenSet::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read tokens file ", path));
  std::ostringstream text;
  text << in.rdbuf();
  absl::StatusOr<TokenSet> set = from_text(text.str());
  if (set.ok() && !set->enabled())
    return absl::InvalidArgumentError(absl::StrCat("tokens file ", path, " holds no token"));
  return set;
}

bool TokenSet::allows(std::string_view token) const {
  bool found = false;
  for (const std::string& t : tokens_)  // no early exit: the time does not tell which token matched
    found |= t.size() == token.size() && CRYPTO_memcmp(t.data(), token.data(), t.size()) == 0;
  return found;
}

absl::Status TokenSet::check_header(std::string_view authorization) const {
  if (!enabled()) return absl::OkStatus();
  if (authorization.empty())
    return absl::UnauthenticatedError("this call needs 'authorization: Bearer <token>' metadata");
  constexpr std::string_view kScheme = "bearer ";
  if (authorization.size() <= kScheme.size() || !starts_with_ignore_case(authorization, kScheme))
    return absl::UnauthenticatedError("authorization metadata must be 'Bearer <token>'");
  const std::string_view token = trim(authorization.substr(kScheme.size()));
  if (token.empty() || !allows(token))
    return absl::UnauthenticatedError("invalid bearer token");
  return absl::OkStatus();
}

absl::Status TokenSet::check(const grpc::CallbackServerContext& context) const {
  if (!enabled()) return absl::OkStatus();
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end()) return check_header("");
  return check_header(std::string_view(it->second.data(), it->second.size()));
}

}  // namespace autorig::server
