target_sources(autorig_core PRIVATE
  models/blocks.cpp
  models/bone_distance.cpp
  models/model_config.cpp
  models/pct_baseline.cpp
  models/pct_encoder.cpp
  models/point_latent_mlp.cpp
  models/ptcnn.cpp
  models/ptcnn_backbone.cpp
  models/ptcnn_vote.cpp
  models/registry.cpp)
