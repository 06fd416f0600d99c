// Training curves from a run's metrics.jsonl (core/train/train_log.h), for plots.
//
// Series, each a list of (global step, value) in file order:
//   "train/<term>"          per-step values (loss terms, lr, grad_norm, samples_per_second, …)
//   "epoch/train/<term>"    per-epoch means
//   "validation/<metric>"   per-epoch validation metrics
// A resumed run appends to the same file; a step that appears again (the steps after the
// checkpoint were redone) replaces the later part of its series, so curves stay monotone in
// step.  Lines that are not JSON objects are skipped and counted.
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace autorig::train {

struct Curves {
  std::map<std::string, std::vector<std::pair<double, double>>> series;
  int bad_lines = 0;
};

Curves read_curves(std::string_view jsonl);

}  // namespace autorig::train
