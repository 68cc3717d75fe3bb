# zlib: the CRC-32 (base/crc32.h).
find_package(ZLIB REQUIRED)
danceformer_add_stage(base SYSTEM ZLIB::ZLIB)
