// Early returns for absl::Status / absl::StatusOr (absl has no public macros for these).
#pragma once

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#define AR_CONCAT_INNER(a, b) a##b
#define AR_CONCAT(a, b) AR_CONCAT_INNER(a, b)

#define AR_RETURN_IF_ERROR(expr)                  \
  do {                                            \
    const ::absl::Status ar_status_ = (expr);     \
    if (!ar_status_.ok()) return ar_status_;      \
  } while (false)

#define AR_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                             \
  if (!tmp.ok()) return tmp.status();            \
  lhs = std::move(*tmp)

#define AR_ASSIGN_OR_RETURN(lhs, expr) AR_ASSIGN_OR_RETURN_IMPL(AR_CONCAT(ar_statusor_, __LINE__), lhs, expr)
