find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
danceformer_add_stage(io DEPS base motion curves SYSTEM nlohmann_json::nlohmann_json ZLIB::ZLIB)
