# train tests: config parsing, dataset split and samples, the loop (checkpoints, exact
# resume, logs, TensorBoard files), data parallelism over thread ranks, synchronized BN
autorig_test(train_test unit
  train/train_config_test.cpp
  train/dataset_test.cpp
  train/trainer_test.cpp
  train/data_parallel_test.cpp
  train/tfevents_test.cpp
  train/validation_test.cpp)
autorig_test(train_gradcheck_test gradcheck train/sync_batchnorm_gradcheck_test.cpp)
autorig_test(train_data_test data train/train_data_test.cpp)

# rig-train under mpirun -np 2 vs 1 rank (the test launches mpirun itself).
autorig_test(rig_train_mpi_test mpi train/rig_train_mpi_test.cpp)
target_compile_definitions(rig_train_mpi_test PRIVATE
  AUTORIG_MPIEXEC="${MPIEXEC_EXECUTABLE}" AUTORIG_RIG_TRAIN="$<TARGET_FILE:rig-train>")
add_dependencies(rig_train_mpi_test rig-train)

# `rigctl plot`, compiled in-process from client/plot_command.cpp (unit)
autorig_test(plot_command_test unit train/plot_test.cpp
  ${PROJECT_SOURCE_DIR}/client/plot_command.cpp ${PROJECT_SOURCE_DIR}/client/ortho_render.cpp)
