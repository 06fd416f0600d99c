autorig_test(nn_layers_test unit nn/layers_test.cpp)
autorig_test(nn_gemm_test unit nn/gemm_test.cpp)
autorig_test(nn_layers_gradcheck_test gradcheck nn/layers_gradcheck_test.cpp)
autorig_test(nn_op_parity_test parity nn/op_parity_test.cpp)
