target_sources(autorig_core PRIVATE
  predict/rigger.cpp)
