// Row ↔ message conversions shared by the JobStore's source files (not a public header).
#pragma once

#include "autorig/v1/rig_service.pb.h"
#include "server/sqlite.h"

#include <cstdint>

namespace autorig::server::rows {

inline constexpr const char* kArtifactColumns = "id, kind, name, job_id, bytes, sha256, created_ms";

inline autorig::v1::Artifact artifact_from_row(const sqlite::Statement& row) {
  autorig::v1::Artifact a;
  a.set_id(row.column_text(0));
  a.set_kind(row.column_text(1));
  a.set_name(row.column_text(2));
  a.set_job_id(row.column_text(3));
  a.set_bytes(static_cast<std::uint64_t>(row.column_int(4)));
  a.set_sha256(row.column_text(5));
  a.set_created_unix_ms(row.column_int(6));
  return a;
}

}  // namespace autorig::server::rows
