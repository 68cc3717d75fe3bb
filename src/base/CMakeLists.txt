# zlib: the CRC-32 (base/crc32.h); nlohmann/json: base/json_file.h.
find_package(ZLIB REQUIRED)
find_package(nlohmann_json REQUIRED)
danceformer_add_stage(base SYSTEM ZLIB::ZLIB nlohmann_json::nlohmann_json)
