# io tests
autorig_test(io_test unit io/npy_test.cpp io/zip_writer_test.cpp io/bounded_json_test.cpp)
