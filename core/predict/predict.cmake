target_sources(autorig_core PRIVATE
  predict/cloud_ensemble.cpp
  predict/mirror_average.cpp
  predict/rigger.cpp)
