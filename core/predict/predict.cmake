target_sources(autorig_core PRIVATE
  predict/cloud_ensemble.cpp
  predict/rig_input.cpp
  predict/mirror_average.cpp
  predict/rigger.cpp)
