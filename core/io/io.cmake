# io
target_sources(autorig_core PRIVATE io/npy.cpp)
target_sources(autorig_core PRIVATE io/npz_writer.cpp)  # npz archives, competition files
target_sources(autorig_core PRIVATE io/sha256.cpp)  # artifact checksums (OpenSSL)
target_sources(autorig_core PRIVATE io/zip_writer.cpp)  # zip archives: npz, batch-prediction results
target_sources(autorig_core PRIVATE io/bounded_json.cpp)  # JSON from outside, depth- and size-limited
