// `rigctl plot LOG.jsonl -o OUT.png [--width W]`: the curves of a training run's
// metrics.jsonl (core/train/train_log.h) as one PNG — the training loss per step with its
// epoch means, each validation metric per epoch, and the learning rate; log-scaled y axes
// where every value is positive.
// Exit status: 0 written, 1 the log could not be read or the PNG written, 2 a bad command line.
#pragma once

#include "client/ortho_render.h"
#include "core/train/plot.h"

#include <string>
#include <vector>

namespace autorig::client {

// The picture of the curves (panel layout above); `width` is the whole image's.
Image render_curves(const train::Curves& curves, int width = 1000);

int run_plot(const std::vector<std::string>& args);

}  // namespace autorig::client
