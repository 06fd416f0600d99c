autorig_test(predict_test unit predict/rigger_test.cpp)
autorig_test(predict_mirror_average_test unit predict/mirror_average_test.cpp)
