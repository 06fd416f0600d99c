#include "tests/integration/job_events.h"

#include "client/job_watch.h"

#include <nlohmann/json.hpp>

namespace autorig::itest {

namespace v1 = autorig::v1;

v1::SubmitJobRequest small_training_job(const std::string& key, int epochs, int steps, int checkpoint_every) {
  v1::SubmitJobRequest r;
  r.set_idempotency_key(key);
  auto* t = r.mutable_spec()->mutable_train();
  t->set_model("ptcnn-skeleton");
  t->set_epochs(static_cast<std::uint32_t>(epochs));
  t->set_batch_size(2);  // one character per rank
  t->set_learning_rate(1e-3);
  t->set_seed(3);
  t->set_checkpoint_every_steps(static_cast<std::uint32_t>(checkpoint_every));
  // A few of the server's default characters, small clouds, a narrow network, cheap validation.
  const nlohmann::json config = {
      {"data", {{"max_files", 4}, {"validation_fraction", 0.25}, {"points", 256}, {"vertex_samples", 128}}},
      {"model", {{"stem", 16}, {"local1", 32}, {"local2", 32}, {"npoint1", 128}, {"npoint2", 64}, {"nsample", 8},
                 {"heads", 2}, {"head_hidden", 64}, {"fuse", 64}}},
      {"validation", {{"batch_size", 2}, {"max_vertices", 512}, {"vertex_loss_poses", 1}}},
      {"steps_per_epoch", steps},
      {"tensorboard", false}};
  t->set_config_json(config.dump());
  return r;
}

std::string submit(client::ServiceClient& c, const v1::SubmitJobRequest& request) {
  v1::SubmitJobResponse response;
  auto ctx = c.context();
  const grpc::Status st = c.stub().SubmitJob(ctx.get(), request, &response);
  EXPECT_TRUE(st.ok()) << client::status_code_name(st.error_code()) << ": " << st.error_message();
  return response.job_id();
}

std::vector<v1::JobEvent> read_events_until(client::ServiceClient& c, const std::string& job, std::uint64_t after,
                                            const std::function<bool(const v1::JobEvent&)>& done,
                                            std::chrono::seconds timeout) {
  std::vector<v1::JobEvent> events;
  v1::WatchJobRequest request;
  request.set_job_id(job);
  request.set_after_sequence(after);
  auto ctx = c.context(static_cast<double>(timeout.count()));
  auto reader = c.stub().WatchJob(ctx.get(), request);
  v1::JobEvent e;
  bool found = false;
  while (reader->Read(&e)) {
    events.push_back(e);
    if (done(e)) {
      found = true;
      ctx->TryCancel();
      break;
    }
  }
  const grpc::Status st = reader->Finish();
  EXPECT_TRUE(found) << "job " << job << ": the awaited event did not come (" << events.size()
                     << " events; stream " << client::status_code_name(st.error_code()) << " " << st.error_message()
                     << ")";
  return events;
}

std::vector<v1::JobEvent> follow_to_end(client::ServiceClient& c, const std::string& job, v1::Job* final_job,
                                        std::uint64_t after) {
  std::vector<v1::JobEvent> events;
  client::WatchOptions options;
  options.after_sequence = after;
  options.reconnect_for_seconds = 60;
  const client::WatchOutcome outcome =
      client::watch_job(c, job, options, [&](const v1::JobEvent& e) { events.push_back(e); });
  if (final_job) *final_job = outcome.job;
  return events;
}

v1::Job get_job(client::ServiceClient& c, const std::string& job) {
  v1::GetJobRequest request;
  request.set_job_id(job);
  v1::Job out;
  auto ctx = c.context();
  const grpc::Status st = c.stub().GetJob(ctx.get(), request, &out);
  EXPECT_TRUE(st.ok()) << st.error_message();
  return out;
}

bool is_state(const v1::JobEvent& e, v1::JobState s) { return e.has_state() && e.state().state() == s; }

::testing::AssertionResult contiguous(const std::vector<v1::JobEvent>& events, std::uint64_t after) {
  std::uint64_t expect = after + 1;
  for (const auto& e : events) {
    if (e.sequence() != expect)
      return ::testing::AssertionFailure() << "sequence " << e.sequence() << " where " << expect << " was due";
    ++expect;
  }
  return ::testing::AssertionSuccess();
}

}  // namespace autorig::itest
