#include "sandbox/assimp_sandbox.h"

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

namespace autorig::sandbox {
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

// rig-import run once: `args` after the helper's path, `input` on its stdin, its stdout
// collected (at most max_answer bytes) until it exits or the sandbox's timeout kills it.
// The status is about the child (spawn, timeout, signal, size); the answer and exit code are
// for the caller to read.
struct ChildRun {
  std::string answer;
  int exit_code = -1;
};
absl::StatusOr<ChildRun> run_helper(std::vector<std::string> args, std::string_view input, std::size_t max_answer,
                                    const std::string& what, const SandboxLimits& sandbox) {
  int in_pipe[2], out_pipe[2];
  if (::pipe2(in_pipe, O_CLOEXEC) != 0) return errno_error("pipe");
  Fd in_read(in_pipe[0]), in_write(in_pipe[1]);
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) return errno_error("pipe");
  Fd out_read(out_pipe[0]), out_write(out_pipe[1]);

  args.insert(args.begin(), sandbox.helper);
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
  if (input.empty()) in_write.reset();

  // Write the input and read the answer at once (either pipe may fill), until the deadline.
  const auto deadline = std::chrono::steady_clock::now() + sandbox.timeout;
  ChildRun run;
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
      const ssize_t k = ::write(in_write.get(), input.data() + written, input.size() - written);
      if (k > 0) written += static_cast<std::size_t>(k);
      if (k < 0 && errno != EAGAIN && errno != EINTR) in_write.reset();  // the child stopped reading
      if (written == input.size()) in_write.reset();                      // EOF for the child
    }
    if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) {
      const ssize_t k = ::read(out_read.get(), buffer, sizeof buffer);
      if (k == 0) break;  // the child closed its stdout: it is done
      if (k < 0) {
        if (errno == EINTR || errno == EAGAIN) continue;
        break;
      }
      run.answer.append(buffer, static_cast<std::size_t>(k));
      if (run.answer.size() > max_answer) {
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
    return absl::DeadlineExceededError(
        absl::StrCat(what, " did not finish within ", sandbox.timeout.count(), " ms (import_timeout_ms)"));
  if (too_big) return absl::InvalidArgumentError(absl::StrCat(what, ": its answer is too large"));
  if (WIFSIGNALED(status))
    return absl::InvalidArgumentError(absl::StrCat(what, " (rig-import) ended by signal ", WTERMSIG(status),
                                                   " (a crash, or its memory or CPU limit)"));
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

// The status of an exit 3 answer, "<absl status code> <message>"; else Internal.
absl::Status helper_error(const ChildRun& run, const std::string& source) {
  const std::size_t space = run.answer.find(' ');
  int code = 0;
  if (run.exit_code == 3 && space != std::string::npos && absl::SimpleAtoi(run.answer.substr(0, space), &code) &&
      code > 0 && code <= 16)
    return absl::Status(static_cast<absl::StatusCode>(code), run.answer.substr(space + 1));
  return absl::InternalError(absl::StrCat(source, ": rig-import exited with status ", run.exit_code));
}

std::string cpu_seconds(const SandboxLimits& sandbox) {
  return std::to_string(std::max<long>(1, static_cast<long>((sandbox.timeout.count() + 999) / 1000)));
}

}  // namespace

absl::StatusOr<mesh::RiggedAsset> import_in_sandbox(std::string_view bytes, const std::string& format,
                                                    const std::string& source, const mesh::ImportLimits& limits,
                                                    const SandboxLimits& sandbox) {
  if (sandbox.helper.empty())
    return absl::UnimplementedError(absl::StrCat(source, ": ", format, " needs rig-import, which this process cannot find"));
  const std::size_t max_answer = static_cast<std::size_t>(limits.max_decoded_bytes) +
                                 static_cast<std::size_t>(limits.max_vertices) * 12 +
                                 static_cast<std::size_t>(limits.max_faces) * 12 + (64u << 20);
  absl::StatusOr<ChildRun> run = run_helper(
      {format, std::to_string(limits.max_vertices), std::to_string(limits.max_faces), std::to_string(limits.max_bones),
       std::to_string(limits.max_decoded_bytes), std::to_string(sandbox.memory_bytes), cpu_seconds(sandbox), source},
      bytes, max_answer, absl::StrCat(source, ": the ", format, " importer"), sandbox);
  if (!run.ok()) return run.status();
  if (run->exit_code == 0) return mesh::decode_asset(run->answer, limits);
  return helper_error(*run, source);
}

absl::StatusOr<mesh::PackedGlb> convert_in_sandbox(const std::string& path, const mesh::ImportLimits& limits,
                                                   const SandboxLimits& sandbox) {
  if (sandbox.helper.empty())
    return absl::UnimplementedError(absl::StrCat(path, ": converting it needs rig-import, which this process cannot find"));
  const std::size_t max_answer = static_cast<std::size_t>(limits.max_file_bytes) +
                                 static_cast<std::size_t>(limits.max_decoded_bytes) + (64u << 20);
  absl::StatusOr<ChildRun> run =
      run_helper({"--to-glb", std::to_string(limits.max_file_bytes), std::to_string(sandbox.memory_bytes),
                  cpu_seconds(sandbox), path},
                 {}, max_answer, absl::StrCat(path, ": the conversion to GLB"), sandbox);
  if (!run.ok()) return run.status();
  if (run->exit_code != 0) return helper_error(*run, path);
  absl::StatusOr<mesh::PackedGlb> packed = decode_packed_glb(run->answer);
  if (!packed.ok()) return absl::InternalError(absl::StrCat(path, ": rig-import's GLB: ", packed.status().message()));
  return packed;
}

std::string encode_packed_glb(const mesh::PackedGlb& packed) {
  std::string out = absl::StrCat(packed.glb.size(), "\n", packed.glb);
  for (const std::string& w : packed.warnings) absl::StrAppend(&out, w, "\n");
  return out;
}

absl::StatusOr<mesh::PackedGlb> decode_packed_glb(std::string_view bytes) {
  const std::size_t eol = bytes.find('\n');
  std::uint64_t size = 0;
  if (eol == std::string_view::npos || !absl::SimpleAtoi(std::string(bytes.substr(0, eol)), &size) || size > bytes.size() - eol - 1)
    return absl::InvalidArgumentError("not a length-prefixed GLB");
  mesh::PackedGlb out;
  out.glb = std::string(bytes.substr(eol + 1, size));
  std::string_view rest = bytes.substr(eol + 1 + size);
  while (!rest.empty()) {
    const std::size_t end = rest.find('\n');
    out.warnings.emplace_back(rest.substr(0, end));
    rest = end == std::string_view::npos ? std::string_view{} : rest.substr(end + 1);
  }
  return out;
}

mesh::ImportLimits sandboxed(mesh::ImportLimits limits, const SandboxLimits& sandbox) {
  limits.assimp_reader = [sandbox](std::string_view bytes, const std::string& format, const std::string& source,
                                   const mesh::ImportLimits& l) {
    mesh::ImportLimits plain = l;
    plain.assimp_reader = nullptr;
    return import_in_sandbox(bytes, format, source, plain, sandbox);
  };
  limits.assimp_converter = [sandbox](const std::string& path, const mesh::ImportLimits& l) {
    return convert_in_sandbox(path, l, sandbox);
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

}  // namespace autorig::sandbox
