# train: datasets, samples and augmentation, the training loop, validation, logs
# (docs/training.md)
target_sources(autorig_core PRIVATE
  train/train_config.cpp
  train/dataset.cpp
  train/sample.cpp
  train/validation.cpp
  train/tfevents.cpp
  train/train_log.cpp
  train/plot.cpp
  train/trainer.cpp)
