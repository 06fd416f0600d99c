target_sources(autorig_core PRIVATE
  nn/activation.cpp
  nn/batchnorm.cpp
  nn/conv_bn_act.cpp
  nn/dense.cpp
  nn/fused_local_op.cpp
  nn/gemm.cpp
  nn/sgemm_avx512.cpp
  nn/grouping.cpp
  nn/joint_vote.cpp
  nn/multihead_attention.cpp
  nn/offset_attention.cpp
  nn/point_transformer_last.cpp
  nn/pooling.cpp
  nn/thread_pool.cpp)
