# rig-worker: the MPI Communicator, lease client, predict and train runners.
