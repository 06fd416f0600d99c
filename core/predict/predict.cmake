target_sources(autorig_core PRIVATE
  predict/mirror_average.cpp
  predict/rigger.cpp)
