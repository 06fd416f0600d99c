// A training configuration small enough for unit tests (seconds): a reduced-width network,
// 64-point clouds, coarse synthetic characters.
#pragma once

#include "core/train/trainer.h"

namespace autorig::testing {

inline train::TrainConfig tiny_config(train::TrainMode mode = train::TrainMode::kSkeleton) {
  train::TrainConfig c;
  c.mode = mode;
  auto tiny = [](models::ModelConfig& m, const char* name) {
    m.model = name;
    m.embed = 16;
    m.fuse = 32;
    m.hidden1 = 16;
    m.hidden2 = 16;
    m.feat = 16;
    m.mlp_hidden = 16;
    m.stem = 8;
    m.local1 = 16;
    m.local2 = 16;
    m.npoint1 = 32;
    m.npoint2 = 16;
    m.nsample = 8;
    m.heads = 4;
    m.head_hidden = 16;
    m.skin_feat = 16;
    m.skin_hidden = 16;
    m.seed = 5;
  };
  tiny(c.model, mode == train::TrainMode::kSkin ? "ptcnn-skin" : "ptcnn-skeleton");
  tiny(c.skin_model, "ptcnn-skin");
  c.data.synthetic_train = 6;
  c.data.synthetic_validation = 2;
  c.data.synthetic_cells_per_height = 30;
  c.data.synthetic_min_vertices = 0;
  c.data.synthetic_max_vertices = 0;
  c.data.points = 64;
  c.data.vertex_samples = 32;
  c.validation.max_vertices = 256;
  c.validation.vertex_loss_poses = 2;
  c.validation.batch_size = 2;
  c.epochs = 2;
  c.batch_size = 2;
  c.optim.lr = 1e-3;
  c.optim.warmup_epochs = 1;
  c.tensorboard = true;
  return c;
}

}  // namespace autorig::testing
