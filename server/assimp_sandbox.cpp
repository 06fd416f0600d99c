#include "server/assimp_sandbox.h"

#include "core/mesh/asset_codec.h"

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <vector>

extern char** environ;

namespace autorig::server {
namespace {

class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  void reset() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_;
};

absl::Status errno_error(const std::string& what) {
  return absl::InternalError(absl::StrCat("import sandbox: ", what, ": ", std::strerror(errno)));
}

}  // namespace

absl::StatusOr<mesh::RiggedAsset> import_in_sandbox(std::string_view bytes, const std::string& format,
                                                    const std::string& source, const mesh::ImportLimits& limits,
                                                    const SandboxLimits& sandbox) {
  if (sandbox.helper.empty()) return absl::UnimplementedError(absl::StrCat(source, ": ", format, " needs rig-import, which this server cannot find"));
  int in_pipe[2], out_pipe[2];
  if (::pipe2(in_pipe, O_CLOEXEC) != 0) return errno_error("pipe");
  Fd in_read(in_pipe[0]), in_write(in_pipe[1]);
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) return errno_error("pipe");
  Fd out_read(out_pipe[0]), out_write(out_pipe[1]);

  const long cpu_seconds = std::max<long>(1, static_cast<long>((sandbox.timeout.count() + 999) / 1000));
  std::vector<std::string> args = {sandbox.helper,
                                   format,
                                   std::to_string(limits.max_vertices),
                                   std::to_string(limits.max_faces),
                                   std::to_string(limits.max_bones),
                                   std::to_string(limits.max_decoded_bytes),
                                   std::to_string(sandbox.memory_bytes),
                                   std::to_string(cpu_seconds),
                                   source};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in_read.get(), STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&actions, out_write.get(), STDOUT_FILENO);
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, sandbox.helper.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    errno = rc;
    return errno_error(absl::StrCat("spawn ", sandbox.helper));
  }
  in_read.reset();
  out_write.reset();
  ::fcntl(in_write.get(), F_SETFL, O_NONBLOCK);

  // Write the file and read the answer at once (either pipe may fill), until the deadline.
  const auto deadline = std::chrono::steady_clock::now() + sandbox.timeout;
  const std::size_t max_answer = static_cast<std::size_t>(limits.max_decoded_bytes) +
                                 static_cast<std::size_t>(limits.max_vertices) * 12 +
                                 static_cast<std::size_t>(limits.max_faces) * 12 + (64u << 20);
  std::string answer;
  std::size_t written = 0;
  bool timed_out = false, too_big = false;
  char buffer[1 << 16];
  for (;;) {
    pollfd fds[2] = {{out_read.get(), POLLIN, 0}, {in_write.get(), POLLOUT, 0}};
    const nfds_t n = in_write.get() >= 0 ? 2 : 1;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    if (::poll(fds, n, static_cast<int>(left.count())) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (n == 2 && (fds[1].revents & (POLLOUT | POLLERR | POLLHUP))) {
      const ssize_t k = ::write(in_write.get(), bytes.data() + written, bytes.size() - written);
      if (k > 0) written += static_cast<std::size_t>(k);
      if (k < 0 && errno != EAGAIN && errno != EINTR) in_write.reset();  // the child stopped reading
      if (written == bytes.size()) in_write.reset();                      // EOF for the child
    }
    if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) {
      const ssize_t k = ::read(out_read.get(), buffer, sizeof buffer);
      if (k == 0) break;  // the child closed its stdout: it is done
      if (k < 0) {
        if (errno == EINTR || errno == EAGAIN) continue;
        break;
      }
      answer.append(buffer, static_cast<std::size_t>(k));
      if (answer.size() > max_answer) {
        too_big = true;
        break;
      }
    }
  }
  if (timed_out || too_big) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out)
    return absl::DeadlineExceededError(absl::StrCat(source, ": the ", format, " importer did not finish within ",
                                                    sandbox.timeout.count(), " ms (import_timeout_ms)"));
  if (too_big) return absl::InvalidArgumentError(absl::StrCat(source, ": the ", format, " importer's answer is too large"));
  if (WIFSIGNALED(status))
    return absl::InvalidArgumentError(absl::StrCat(source, ": the ", format, " importer (rig-import) ended by signal ",
                                                   WTERMSIG(status), " (a crash, or its memory or CPU limit)"));
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code == 0) return mesh::decode_asset(answer, limits);
  // "<absl status code> <message>" from rig-import.
  const std::size_t space = answer.find(' ');
  int status_code = 0;
  if (code == 3 && space != std::string::npos && absl::SimpleAtoi(answer.substr(0, space), &status_code) &&
      status_code > 0 && status_code <= 16)
    return absl::Status(static_cast<absl::StatusCode>(status_code), answer.substr(space + 1));
  return absl::InternalError(absl::StrCat(source, ": rig-import exited with status ", code));
}

mesh::ImportLimits sandboxed(mesh::ImportLimits limits, const SandboxLimits& sandbox) {
  limits.assimp_reader = [sandbox](std::string_view bytes, const std::string& format, const std::string& source,
                                   const mesh::ImportLimits& l) {
    mesh::ImportLimits plain = l;
    plain.assimp_reader = nullptr;
    return import_in_sandbox(bytes, format, source, plain, sandbox);
  };
  return limits;
}

std::string default_import_helper() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::filesystem::path sibling = self.parent_path() / "rig-import";
    if (std::filesystem::exists(sibling, ec)) return sibling.string();
  }
#ifdef AUTORIG_RIG_IMPORT_PATH
  if (std::filesystem::exists(AUTORIG_RIG_IMPORT_PATH, ec)) return AUTORIG_RIG_IMPORT_PATH;
#endif
  return "";
}

}  // namespace autorig::server
