# rig-worker tests.  MPI tests run their executable under mpirun (2 ranks on 2 cores; root
# needs --allow-run-as-root, more ranks than cores --oversubscribe).
set(AUTORIG_MPIRUN ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} 2 --oversubscribe
    --allow-run-as-root)

add_executable(mpi_communicator_test worker/mpi_communicator_test.cpp)
target_link_libraries(mpi_communicator_test PRIVATE autorig::mpi autorig::warnings GTest::gtest)
target_include_directories(mpi_communicator_test PRIVATE ${PROJECT_SOURCE_DIR})
add_test(NAME mpi_communicator COMMAND ${AUTORIG_MPIRUN} $<TARGET_FILE:mpi_communicator_test>)
set_tests_properties(mpi_communicator PROPERTIES LABELS mpi TIMEOUT 120 RUN_SERIAL TRUE)

# rig-worker against a fake WorkerService, under mpirun (the test launches mpirun itself):
# predict split over 2 ranks, train + cancel, reconnect.
add_executable(worker_mpi_test worker/worker_mpi_test.cpp)
target_link_libraries(worker_mpi_test PRIVATE autorig::worker autorig::warnings GTest::gtest_main)
target_include_directories(worker_mpi_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(worker_mpi_test PRIVATE
  AUTORIG_MPIEXEC="${MPIEXEC_EXECUTABLE}" AUTORIG_RIG_WORKER="$<TARGET_FILE:rig-worker>")
add_dependencies(worker_mpi_test rig-worker)
add_test(NAME worker_mpi COMMAND worker_mpi_test)
set_tests_properties(worker_mpi PROPERTIES LABELS mpi TIMEOUT 300 RUN_SERIAL TRUE)

autorig_test(worker_unit_test unit worker/worker_unit_test.cpp worker/batch_predict_job_test.cpp)
target_link_libraries(worker_unit_test PRIVATE autorig::worker)
