# rig-train: the trainer as a standalone program (`mpirun -np N rig-train --config … --out …`).
add_executable(rig-train rig_train_main.cpp)
target_link_libraries(rig-train PRIVATE autorig::core autorig::mpi spdlog::spdlog autorig::warnings)
