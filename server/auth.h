// Bearer tokens.  A tokens file holds one token per line; blank lines and lines starting
// with '#' are ignored, surrounding whitespace is trimmed.  A call is authorized when its
// `authorization` metadata is "Bearer <token>" for one of the tokens (compared in constant
// time).  An empty TokenSet (no file given) authorizes everything.
#pragma once

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include <string>
#include <string_view>
#include <vector>

namespace grpc {
class CallbackServerContext;
}

namespace autorig::server {

class TokenSet {
 public:
  TokenSet() = default;
  static absl::StatusOr<TokenSet> from_text(std::string_view text);
  static absl::StatusOr<TokenSet> load(const std::string& path);

  bool enabled() const { return !tokens_.empty(); }
  std::size_t size() const { return tokens_.size(); }
  bool allows(std::string_view token) const;
  // Unauthenticated unless enabled() is false or the header names a known token.
  absl::Status check_header(std::string_view authorization) const;
  absl::Status check(const grpc::CallbackServerContext& context) const;

 private:
  std::vector<std::string> tokens_;
};

}  // namespace autorig::server
