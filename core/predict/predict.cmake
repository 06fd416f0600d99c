target_sources(autorig_core PRIVATE
  predict/cloud_ensemble.cpp
  predict/rig_input.cpp
  predict/test_time.cpp
  predict/mirror_average.cpp
  predict/rigger.cpp
  predict/section_centring.cpp)
