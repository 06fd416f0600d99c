// rigctl: autorig's command-line tool.  Subcommands grow with the service.
#include "client/demo_command.h"
#include "client/eval_command.h"
#include "client/inspect_command.h"
#include "client/render_command.h"
#include "client/synth_command.h"
#include "client/convert_command.h"
#include "client/predict_command.h"
#include "client/predict_job_command.h"
#include "client/job_commands.h"
#include "client/artifact_commands.h"
#include "client/serve_command.h"
#include "client/service_client.h"
#include "client/plot_command.h"
#include "client/plot_job_command.h"
#include "client/evaluate_command.h"
#include "client/export_model_command.h"
// [includes: one line a command above this marker]
#include "core/models/model.h"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace {

constexpr const char* kUsage =
    "usage: rigctl <command> [options]\n"
    "  models --local         list the networks built into rigctl and their parameter counts\n"
    "  demo [--out DIR] [--skeleton-model NAME] [--skin-model NAME]\n"
    "                         predict a skeleton and skin with untrained networks, in-process\n"
    "  eval --gt DIR --pred DIR [--json]  score competition-layout predictions (docs/metrics.md)\n"
    "  inspect FILE [--json]  what an import finds: counts, source bone of each joint, missing\n"
    "  synth --count N --out DIR [--seed S] [--format npz|glb|both]  synthetic rigged characters\n"
    "  render (FILE | --synth SEED) --out PNG [--weights]  front/side picture with the joints\n"
    "  convert IN OUT.glb|OUT.npz [--naming vrm|mixamo|standard] [--influences N] [--normalize] [--allow-missing] [--deflate]  rigged file -> standard 22-joint rig\n"
    "  predict MESH|DIR [-o OUT.glb|DIR] [--npy DIR] [--naming vrm|mixamo] [--concurrency C]  rig through rig-server\n"
    "  serve [--listen ADDR] [--metrics ADDR] [--data DIR] [--ranks N]  rig-server + an mpirun worker pool here\n"
    "  train --model M [--dataset PATH|ID] [--epochs N] [--batch-size B] [--lr X] [--config F.json] [--detach]\n"
    "  watch JOB [--after SEQ]   jobs [JOB] [--state S]   cancel JOB   delete JOB\n"
    "  download ARTIFACT -o FILE   upload FILE   delete-artifact ARTIFACT\n"
    "  models [--local] [--set-skeleton ID] [--set-skin ID]\n"
    "  plot LOG.jsonl|JOB -o PNG  the training curves of a run's metrics.jsonl, or of a job on rig-server\n"
    "  evaluate --config TRAIN.json (--skeleton CKPT [--skin CKPT] | --template) [--repose DEG] [--json]\n"
    "  evaluate --character FILE [--character FILE ...] --skeleton CKPT --skin CKPT [--repose DEG] [--json]\n"
    "                             validation identities scored at rest or re-posed\n"
    "  export-model IN.ckpt OUT.ckpt [--float32]  a checkpoint as a float16 model to ship\n"
    "service commands take --server ADDR (default $AUTORIG_SERVER or 127.0.0.1:50051), --token T\n"
    "($AUTORIG_TOKEN), --tls-ca FILE, --timeout SEC and --json; exit status: 0 ok, 1 other, 2 usage,\n"
    "3 invalid input, 4 not found, 5 unavailable, 6 unauthenticated, 7 resource exhausted,\n"
    "8 job failed or cancelled (docs/cli.md)\n"
    "  predict-job PATH|DATASET_ID [-o OUT.zip|DIR] [--glb] [--top-k K] [--seed S] [--skeleton-model ID]\n"
    "              [--skin-model ID] [--key K] [--detach]  rig every mesh of a dataset as a job on rig-server\n"
    // [usage: one line a command above this marker]
    "";

int list_models() {
  for (const auto& name : autorig::models::model_names()) {
    autorig::models::ModelConfig c;
    c.model = name;
    const bool skin = autorig::models::model_kind(name) == autorig::models::ModelKind::kSkin;
    const long params = skin ? static_cast<long>(autorig::models::make_skin_model<float>(c)->params().size())
                             : static_cast<long>(autorig::models::make_skeleton_model<float>(c)->params().size());
    std::printf("%-24s %-9s %10ld parameters\n", name.c_str(), skin ? "skin" : "skeleton", params);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  const std::string command = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  // Logs on stderr: stdout is for results (and --json).
  spdlog::set_default_logger(spdlog::stderr_color_mt("rigctl"));
  try {
    if (command == "models") {
      // --local: the networks of this binary; otherwise the server's models.
      if (std::find(args.begin(), args.end(), "--local") != args.end()) return list_models();
      return autorig::client::run_models(args);
    }
    if (command == "demo") return autorig::client::run_demo(args);
    if (command == "eval") return autorig::client::run_eval(args);
    if (command == "inspect") return autorig::client::run_inspect(args);
    if (command == "synth") return autorig::client::run_synth(args);
    if (command == "render") return autorig::client::run_render(args);
    if (command == "convert") return autorig::client::run_convert(args);
    if (command == "predict") return autorig::client::run_predict(args);
    if (command == "serve") return autorig::client::run_serve(args);
    if (command == "train") return autorig::client::run_train(args);
    if (command == "watch") return autorig::client::run_watch(args);
    if (command == "jobs") return autorig::client::run_jobs(args);
    if (command == "cancel") return autorig::client::run_cancel(args);
    if (command == "delete") return autorig::client::run_delete(args);
    if (command == "delete-artifact") return autorig::client::run_delete_artifact(args);
    if (command == "upload") return autorig::client::run_upload(args);
    if (command == "download") return autorig::client::run_download(args);
    if (command == "plot") return autorig::client::run_plot_job(args);  // JOB, or a local LOG.jsonl
    if (command == "evaluate") return autorig::client::run_evaluate(args);
    if (command == "export-model") return autorig::client::run_export_model(args);
    if (command == "predict-job") return autorig::client::run_predict_job(args);
    // [dispatch: one line a command above this marker]
    if (command == "help" || command == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "rigctl: unknown command \"%s\"\n%s", command.c_str(), kUsage);
    return 2;
  } catch (const autorig::client::RpcError& e) {
    std::fprintf(stderr, "rigctl %s: %s\n", command.c_str(), e.what());
    return autorig::client::exit_code_for(e.status().error_code());
  } catch (const autorig::client::CommandError& e) {
    std::fprintf(stderr, "rigctl %s: %s\n", command.c_str(), e.what());
    return e.code();
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rigctl %s: %s\n", command.c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rigctl %s: %s\n", command.c_str(), e.what());
    return 1;
  }
}
