find_package(ZLIB REQUIRED)
danceformer_add_stage(render DEPS base motion SYSTEM ZLIB::ZLIB)
