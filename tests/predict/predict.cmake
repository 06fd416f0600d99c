autorig_test(predict_test unit predict/rigger_test.cpp)
